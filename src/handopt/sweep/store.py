"""The results dataset: atomic Parquet part files, a manifest, a lock, resume (§8).

Layout of ``results.parquet/``::

    _manifest.json        config, its hash, handopt version, seed
    _lock                 present while a sweep writes (pid@host)
    part-<hash>.parquet   one per finished task, written to a temp name then renamed

Files starting with ``_`` or ``.`` are ignored by Parquet readers, so
``pandas.read_parquet("results.parquet")`` reads exactly the parts. A part being written
is ``.tmp-<pid>-part-<hash>.parquet.partial``: it does not end in ``.parquet`` either, so
a glob such as DuckDB's ``'results.parquet/*.parquet'`` never matches a half-written file.

Every part file carries, in its Parquet schema metadata, the hash of the config it was
computed for (:data:`HASH_KEY`) and the families' model revisions (:data:`REVISION_KEY`):
a part copied in from another config's dataset is found (by the sweep and by
:func:`read_results`) instead of being counted as done, and a damaged manifest can be
rebuilt when every part says it is this config's. Parts written before hashes were kept
carry none; they are accepted as the manifest's.
"""
from __future__ import annotations

import hashlib
import json
import os
import socket
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from handopt.families.base import COMMON_COLUMNS, ROW_TAIL
from handopt.families.registry import FAMILIES, get

__all__ = ["StoreError", "ResultStore", "results_schema", "MANIFEST",
           "REQUIRED_COLUMNS", "HASH_KEY", "REVISION_KEY", "part_stamp"]

MANIFEST = "_manifest.json"
LOCK = "_lock"
#: Parquet schema-metadata key of a part file: the config hash its rows are of.
HASH_KEY = "handopt.config_hash"
#: Parquet schema-metadata key of a part file: the model revisions (JSON) it was scored with.
REVISION_KEY = "handopt.model_revision"
#: Columns every results file has, whatever its families.
REQUIRED_COLUMNS = COMMON_COLUMNS + ("object",) + ROW_TAIL


def results_schema(families) -> pa.Schema:
    """The columns of a dataset of ``families`` (names): the common ones, each family's
    parameters (int64 where the family says so) and metrics, in registration order.

    Every part file of a dataset has this schema, so Parquet readers read the parts of a
    mixed dataset as one table; a column of another family is null in a row.
    """
    fams = [get(name) for name in FAMILIES if name in set(families)]
    params, metrics = {}, {}
    for fam in fams:
        for c in fam.param_columns:
            kind = pa.int64() if c in fam.integer_columns else pa.float64()
            params[c] = kind if params.get(c, kind) == kind else pa.float64()
        metrics.update({m: pa.float64() for m in fam.metrics})
    return pa.schema(
        [(c, pa.string()) for c in COMMON_COLUMNS] + list(params.items()) + [("object", pa.string())]
        + list(metrics.items()) + [("valid", pa.bool_()), ("error", pa.string()), ("eval_seconds", pa.float64())])


class StoreError(RuntimeError):
    """A results directory that cannot be used (wrong config, locked, unwritable)."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _short_list(names: list, most: int = 3) -> str:
    """``a, b, c and 4 more``: the first ``most`` names, in the order given."""
    return ", ".join(names[:most]) + (f" and {len(names) - most} more" if len(names) > most else "")


def _reason(exc: OSError) -> str:
    """One-line cause of an OSError (Arrow's own IO errors have no strerror)."""
    return exc.strerror or " ".join(str(exc).split()) or type(exc).__name__


def part_stamp(metadata) -> tuple[str | None, dict | None]:
    """The config hash and model revisions a part file's schema ``metadata`` (bytes keys
    and values, or None) records; ``(None, None)`` for a part written before they were kept."""
    meta = metadata or {}
    h = meta.get(HASH_KEY.encode())
    rev = meta.get(REVISION_KEY.encode())
    try:
        rev = json.loads(rev) if rev is not None else None
    except ValueError:
        rev = None
    return (h.decode(errors="replace") if h is not None else None), rev


def _read_stamp(p: Path) -> tuple[str | None, dict | None]:
    """:func:`part_stamp` of the part file ``p`` (its footer only); raises for an unreadable file."""
    return part_stamp(pq.read_schema(p).metadata)


def _other_models(old: dict | None, new: dict) -> str:
    """The families whose model revision differs between two manifests, as text ('' if
    none). A manifest from before revisions were kept holds revision 1 of every family."""
    if old is None:
        return ""
    was = old.get("model_revision") or {}
    diff = [f"{fam} model revision {was.get(fam, 1)} there, {rev} here"
            for fam, rev in (new.get("model_revision") or {}).items() if was.get(fam, 1) != rev]
    return "; ".join(diff)


class ResultStore:
    """A results directory opened for one sweep."""

    def __init__(self, path):
        self.path = Path(path)
        self._locked = False
        self.schema = None  # the dataset's columns, known once opened
        self.config_hash = None  # the config this sweep is of, known once opened
        self.overwrite = False
        self._stamp = {}  # the schema metadata every part file carries (config hash, model revisions)
        #: part files of another config removed by :meth:`finished` (under ``overwrite``)
        self.foreign_removed: list[str] = []

    # -- opening ---------------------------------------------------------------------
    def open(self, manifest: dict, overwrite: bool = False, log=None) -> None:
        """Create or reuse the directory; refuse a different config unless ``overwrite``.

        An unreadable manifest is rebuilt (and ``log`` told so) when every part file
        carries this config's hash and model revisions; otherwise it is refused unless
        ``overwrite`` (which discards the part files)."""
        if self.path.exists() and not self.path.is_dir():
            raise StoreError(f"{self.path}: exists and is not a results directory")
        if self.path.is_dir() and not (self.path / MANIFEST).exists() and not overwrite:
            try:
                foreign = [p.name for p in self.path.iterdir() if p.name != LOCK and not p.name.startswith(".tmp-")]
            except OSError as exc:
                raise StoreError(f"{self.path}: cannot read the output directory: {_reason(exc)}") from None
            if foreign:  # a sweep would write beside these files, and replace any part-*.parquet
                raise StoreError(f"{self.path}: exists, holds other files ({_short_list(sorted(foreign))}) and no "
                                 f"{MANIFEST}, so it is no results directory; choose another -o, or "
                                 f"--overwrite to write there anyway (its part-*.parquet files are removed)")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"{self.path}: cannot create output directory: {_reason(exc)}") from None
        self._lock()
        try:
            self.config_hash, self.overwrite = manifest["config_hash"], overwrite
            self._stamp = {HASH_KEY: manifest["config_hash"],
                           REVISION_KEY: json.dumps(manifest.get("model_revision") or {}, sort_keys=True)}
            old, damage = self._read_manifest()
            if damage is not None:
                old = self._recover(manifest, damage, overwrite, log)
            stale = old is not None and old.get("config_hash") != manifest["config_hash"]
            if stale and not overwrite:
                raise StoreError(
                    f"{self.path} holds results of a different config (hash {old.get('config_hash', '?')[:12]}, "
                    f"this one {manifest['config_hash'][:12]}); use --overwrite to replace them or choose another -o")
            other = _other_models(old, manifest)
            self.schema = results_schema(manifest.get("model_revision") or {})
            manifest = {**manifest, "columns": self.schema.names}
            if old is not None and old.get("_recovered"):
                old = manifest  # rebuilt from parts that are all this config's: resumed as is
            if old and not stale and not other and old.get("columns") != manifest["columns"] and not overwrite:
                raise StoreError(
                    f"{self.path} holds results in another column layout (an earlier handopt's), which "
                    f"cannot be resumed; use --overwrite to recompute them or choose another -o")
            if other and not overwrite:
                raise StoreError(
                    f"{self.path} holds results of another model ({other}): this handopt scores the same "
                    f"config differently, so they cannot be resumed; use --overwrite to recompute them or "
                    f"choose another -o")
            try:
                if old is None or stale or other:
                    for p in self.path.glob("part-*.parquet"):
                        p.unlink()
                for p in self.path.glob(".tmp-*"):
                    p.unlink()  # left by a killed writer (*.partial; *.parquet from an older handopt): redone
                self._write_json(MANIFEST, manifest)
            except OSError as exc:
                raise StoreError(f"{self.path}: cannot write here: {_reason(exc)}") from None
        except BaseException:
            self.close()
            raise

    def _lock(self) -> None:
        lock = self.path / LOCK
        me = f"{os.getpid()}@{socket.gethostname()}"
        for _ in range(2):
            try:
                fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = lock.read_text(errors="replace").strip() if lock.exists() else ""
                pid, _, host = holder.partition("@")
                if host == socket.gethostname() and pid.isdigit() and not _pid_alive(int(pid)):
                    lock.unlink(missing_ok=True)  # stale: its process is gone
                    continue
                raise StoreError(f"{self.path} is being written by another sweep ({holder or 'unknown holder'}); "
                                 f"wait for it, or remove {lock} if that process is gone") from None
            except OSError as exc:
                raise StoreError(f"{self.path}: cannot write here: {_reason(exc)}") from None
            try:
                with os.fdopen(fd, "w") as fh:
                    fh.write(me)
            except OSError as exc:  # e.g. a full disk: the file exists but names nobody
                lock.unlink(missing_ok=True)
                raise StoreError(f"{self.path}: cannot write here: {_reason(exc)}") from None
            self._locked = True
            return

    def close(self) -> None:
        if self._locked:
            self._locked = False
            try:
                (self.path / LOCK).unlink(missing_ok=True)
            except OSError:  # the directory went away or read-only: nothing more to do
                pass

    # -- reading ---------------------------------------------------------------------
    def manifest(self) -> dict | None:
        """The manifest; None if there is none, ``{}`` if it cannot be read."""
        old, damage = self._read_manifest()
        return {} if damage is not None else old

    def _read_manifest(self) -> tuple[dict | None, str | None]:
        """``(manifest, None)``, ``(None, None)`` without one, or ``(None, what is wrong)``
        for one that is unreadable, not JSON, or not a manifest (no config hash)."""
        p = self.path / MANIFEST
        if not p.exists():
            return None, None
        try:
            data = json.loads(p.read_text())
        except OSError as exc:
            return None, f"cannot read it: {_reason(exc)}"
        except ValueError as exc:
            return None, f"not valid JSON: {' '.join(str(exc).split())[:80]}"
        if not isinstance(data, dict) or not isinstance(data.get("config_hash"), str):
            return None, "no config hash in it"
        return data, None

    def _recover(self, manifest: dict, damage: str, overwrite: bool, log) -> dict | None:
        """What to take an unreadable manifest for: this config's (rebuilt, if every part
        file carries this config's hash and model revisions), or a stale one to replace
        (``overwrite``); otherwise refused."""
        parts = sorted(self.path.glob("part-*.parquet"))
        revs = manifest.get("model_revision") or {}
        doubtful = []
        for p in parts:
            try:
                h, rev = _read_stamp(p)
            except (OSError, pa.ArrowException):  # unreadable: nothing says whose it is
                doubtful.append(f"{p.name}: unreadable")
                continue
            if h is None:
                doubtful.append(f"{p.name}: no hash")
            elif h != manifest["config_hash"]:
                doubtful.append(f"{p.name}: another config")
            elif rev != revs:
                doubtful.append(f"{p.name}: another model")
        where = self.path / MANIFEST
        if not doubtful:
            if log is not None:
                log(f"handopt: {where} was corrupt ({damage}); all {len(parts)} part files carry this config's "
                    f"hash, so it is rewritten and the sweep resumes")
            return {**manifest, "_recovered": True}
        if overwrite:
            return {}  # a stale manifest: the parts are replaced
        k, n = len(doubtful), len(parts)
        rest = f"move {'it' if k == 1 else 'them'} out of {self.path} to resume the rest, or " if k < n else ""
        raise StoreError(
            f"{where} is corrupt ({damage}), and {k} of {n} part files {'is' if k == 1 else 'are'} not marked "
            f"as this config's ({_short_list(doubtful)}), so it cannot be rebuilt; {rest}use --overwrite to discard "
            f"all {n} part files and recompute them, or choose another -o")

    def finished(self) -> tuple[set, list[str]]:
        """Finished (design_id, object) pairs, and the corrupt part files removed.

        Every part is read in full and its schema checked, so a truncated or garbled file
        is found here (and its pairs recomputed), not by a later reader. A part carrying
        another config's hash (copied in from another dataset) is not counted as done:
        the sweep is refused with a :class:`StoreError` naming it, nothing removed;
        under ``overwrite`` it is removed (listed in :attr:`foreign_removed`).
        """
        done, bad, corrupt, foreign = set(), [], [], []
        for p in sorted(self.path.glob("part-*.parquet")):
            try:
                t = pq.read_table(p)
            except Exception as exc:  # truncated or garbled: recompute its pairs
                bad.append(f"{p.name} ({type(exc).__name__})")
                corrupt.append(p)
                continue
            h, _ = part_stamp(t.schema.metadata)
            if h is not None and h != self.config_hash:
                foreign.append(p)  # before the columns: another config's may have other columns
                continue
            if not t.schema.equals(self.schema, check_metadata=False):
                bad.append(f"{p.name} (ValueError)")  # unexpected columns
                corrupt.append(p)
                continue
            done.update(zip(t.column("design_id").to_pylist(), t.column("object").to_pylist()))
        if foreign and not self.overwrite:
            names = [p.name for p in foreign]
            raise StoreError(
                f"{self.path}: {len(names)} part file{'s' * (len(names) > 1)} ({_short_list(names)}) "
                f"{'hold' if len(names) > 1 else 'holds'} results of another config; move "
                f"{'them' if len(names) > 1 else 'it'} out of {self.path} to resume, or use --overwrite "
                f"to discard {'them' if len(names) > 1 else 'it'}")
        for p in corrupt + foreign:
            try:
                p.unlink()
            except OSError as err:
                what = "corrupt" if p in corrupt else "of another config"
                raise StoreError(f"{p}: {what}, and cannot be removed: {_reason(err)}") from None
        self.foreign_removed = [p.name for p in foreign]
        return done, bad

    # -- writing ---------------------------------------------------------------------
    def write_part(self, rows: list[dict]) -> Path:
        """Write rows as one part file, atomically (temp name, fsync, rename)."""
        key = "\n".join(sorted(f"{r['design_id']}|{r['object']}" for r in rows))
        name = f"part-{hashlib.sha256(key.encode()).hexdigest()[:16]}.parquet"
        # not *.parquet: a reader's glob of the directory must not match a half-written file
        tmp = self.path / f".tmp-{os.getpid()}-{name}.partial"
        table = pa.Table.from_pylist(rows, schema=self.schema.with_metadata(self._stamp))
        try:
            pq.write_table(table, tmp)
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, self.path / name)
        except BaseException as exc:  # a full disk, or Ctrl-C / SIGTERM mid-write: no debris
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
            if not isinstance(exc, OSError):
                raise
            raise StoreError(f"{self.path}: cannot write results ({_reason(exc)}); "
                             f"finished parts are kept, re-run the same command to resume") from None
        return self.path / name

    def _write_json(self, name: str, data: dict) -> None:
        tmp = self.path / f".tmp-{name}"
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True, default=str))
        os.replace(tmp, self.path / name)
