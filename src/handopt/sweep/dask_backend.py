"""The Dask cluster backend: connecting to a scheduler, sharing the inputs, one round of
tasks (plain futures, or joblib's Dask backend watched for lost workers) and the isolated
retry of tasks whose workers died.

:mod:`handopt.sweep.backends` dispatches to these and re-exports the public names.
"""
from __future__ import annotations

import threading
import uuid
import warnings

from handopt.sweep.worker import dead_rows, worker_task

__all__ = ["BackendError", "DASK_MISSING", "WorkerLost", "connect_dask", "share_dask"]

DASK_MISSING = "the dask backend needs dask[distributed]: pip install 'handopt[dask]'"


class BackendError(RuntimeError):
    """A backend that cannot be used (dask missing, scheduler unreachable); one line."""


class WorkerLost(RuntimeError):
    """A Dask worker left the cluster while a joblib round was running."""


# --------------------------------------------------------------------------- connecting
def connect_dask(address: str | None = None, scheduler_file: str | None = None, timeout=None):
    """A ``distributed.Client`` for a running scheduler (BackendError if it can't).

    ``timeout`` (seconds) defaults to Dask's ``distributed.comm.timeouts.connect``
    (30 s; e.g. ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s``)."""
    try:
        import distributed
    except ImportError:
        raise BackendError(DASK_MISSING) from None
    where = address or f"the scheduler in {scheduler_file}"
    if scheduler_file is not None:
        address = _scheduler_file_address(scheduler_file)
    _check_address(address, where)
    _probe(address, where, timeout)
    import logging

    # the client's own warnings and errors (a worker lost, the scheduler gone: tracebacks
    # of its comms) would drown the one line the runner prints for them
    logging.getLogger("distributed.client").setLevel(logging.CRITICAL)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # version-mismatch chatter; real errors raise
            kw = {} if timeout is None else {"timeout": timeout}
            return distributed.Client(address, set_as_default=False, **kw)  # the scheduler file's, if given
    except Exception as exc:  # noqa: BLE001 (distributed raises asserts and timeouts too)
        raise _cannot_connect(where, exc) from None


def _cannot_connect(where: str, why) -> BackendError:
    """The one-line error for a scheduler that cannot be reached; ``why`` an exception or text."""
    text = " ".join(str(why).split()) or type(why).__name__
    return BackendError(f"cannot connect to the dask scheduler at {where}: {text}")


def _scheduler_file_address(path: str) -> str:
    """The address in a ``dask scheduler --scheduler-file`` file, or BackendError: a file
    that is empty or half written (its scheduler still starting) made distributed fail
    an assert and leave its client's thread running, so that the process never exited."""
    import json

    try:
        with open(path, encoding="utf-8") as fh:
            info = json.load(fh)
    except FileNotFoundError:
        raise BackendError(f"--scheduler-file {path}: no such file") from None
    except (OSError, ValueError) as exc:
        raise BackendError(f"--scheduler-file {path}: not a scheduler file (expected the JSON that "
                           f"'dask scheduler --scheduler-file' writes: {' '.join(str(exc).split())})") from None
    address = info.get("address") if isinstance(info, dict) else None
    if not isinstance(address, str) or not address:
        raise BackendError(f"--scheduler-file {path}: holds no scheduler address (is the scheduler still starting?)")
    return address


def _probe(address: str, where: str, timeout=None) -> None:
    """BackendError unless a Dask scheduler answers at ``address`` within the connect
    timeout. A port that accepts TCP but speaks no Dask (a dashboard's, say) left
    ``distributed.Client`` waiting for its handshake for ever, whatever its own timeout."""
    import asyncio
    from concurrent.futures import ThreadPoolExecutor

    import dask
    from dask.utils import parse_timedelta
    from distributed.comm import connect

    t = float(timeout) if timeout is not None else parse_timedelta(
        dask.config.get("distributed.comm.timeouts.connect"), default="seconds")
    _reachable(address, where, min(t, TCP_PROBE_SECONDS))

    async def handshake():
        comm = await asyncio.wait_for(connect(address, timeout=t), t)
        await comm.close()

    try:
        with ThreadPoolExecutor(1) as pool:  # its own event loop, whatever loop the caller runs
            pool.submit(asyncio.run, handshake()).result()
    except (asyncio.TimeoutError, TimeoutError):
        raise _cannot_connect(where, f"no dask scheduler answered within {t:g} s (is it the scheduler's "
                                     f"address, not its dashboard's?)") from None
    except MemoryError:  # a handshake read from what is no Dask comm: a size field of garbage
        raise _cannot_connect(where, "something answered, but not as a dask scheduler (is it the scheduler's "
                                     "address and port?)") from None
    except Exception as exc:  # noqa: BLE001 (refused, unreachable, a comm error)
        raise _cannot_connect(where, exc) from None


#: Seconds a plain TCP connect to the scheduler may take before the sweep gives up on it.
#: distributed retries a refused or unanswered connect until its own timeout (30 s by
#: default), so a mistyped port or a host that is down took that long to be named.
TCP_PROBE_SECONDS = 5.0


def _reachable(address: str, where: str, seconds: float) -> None:
    """BackendError at once when nothing listens at a tcp:// ``address`` (refused) or the
    host does not answer within ``seconds``; other protocols are left to distributed."""
    import socket

    from distributed.comm.addressing import parse_address, parse_host_port

    protocol, location = parse_address(address)
    if protocol != "tcp":
        return
    host, port = parse_host_port(location)
    try:
        socket.create_connection((host, port), timeout=seconds).close()
    except ConnectionRefusedError:
        raise _cannot_connect(where, f"connection refused (nothing listens on {host}:{port})") from None
    except (socket.timeout, TimeoutError):
        raise _cannot_connect(where, f"no answer from {host}:{port} within {seconds:g} s") from None
    except OSError as exc:
        raise _cannot_connect(where, exc.strerror or str(exc)) from None


def _check_address(address: str, where: str) -> None:
    """BackendError for an address distributed cannot parse (``foo:bar``), before a client
    exists: a half-built one left a traceback and a 6 s wait behind it."""
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        protocol, location = parse_address(address)
        if protocol in ("tcp", "tls", "ws", "wss"):
            parse_host_port(location)
    except (ValueError, TypeError) as exc:
        raise _cannot_connect(where, f"{exc} (expected an address such as tcp://HOST:8786)") from None


def _identity(x):
    return x


def share_dask(client, st, objects):
    """Send the shared inputs (model settings, object shapes) to the cluster once.

    As the results of tiny tasks rather than ``client.scatter``: scattered data lost with
    a dying worker cannot be recovered (every task needing it is then cancelled), while a
    task's result is simply recomputed by the scheduler. Returns two futures, passed to
    every task in place of the values; designs are small and travel with their task.
    """
    return (client.submit(_identity, st, key=f"handopt-settings-{uuid.uuid4().hex}", pure=False),
            client.submit(_identity, objects, key=f"handopt-objects-{uuid.uuid4().hex}", pure=False))


# --------------------------------------------------------------------------- one round
def _dask_threads(client, timeout: float = 60.0) -> int:
    """Worker threads of the cluster, waiting a while for a first worker."""
    n = sum(client.nthreads().values())
    if n == 0:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except Exception:
            raise BackendError(f"the dask cluster has no workers (waited {timeout:g} s)") from None
        n = sum(client.nthreads().values())
    return n


def _dask_futures_round(idxs, tasks, objects, st, client, dispatched):
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    futs = {}
    for i in idxs:
        dispatched.append(i)
        futs[client.submit(worker_task, i, tasks[i][0], tasks[i][1], objects, st, pure=False)] = i
    try:
        for f in as_completed(list(futs), loop=client.loop):
            try:
                yield f.result()
            except KilledWorker as exc:
                raise WorkerLost(f"a dask task killed its workers ({' '.join(str(exc).split())[:100]})") from None
    finally:
        client.cancel(list(futs))


def _dask_backend(client):
    """joblib's Dask backend, told of failed tasks.

    joblib's own backend only reports a task through its success callback: a task that
    fails at the Dask level (KilledWorker after repeated worker deaths, a cancelled
    future) only gets its concurrent future's exception set, which the generator never
    looks at -- it waits for ever. Here the callback hears of the failure too, and every
    callback is remembered for :class:`_DaskWatch`.
    """
    import asyncio

    from joblib._dask import DaskDistributedBackend

    class HandoptDaskBackend(DaskDistributedBackend):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.all_callbacks = []

        def submit(self, func, callback=None):
            self.all_callbacks.append(callback)
            return super().submit(func, callback)

        async def _collect(self):
            while self._continue:
                async for future, result in self.waiting_futures:
                    cf_future = self._results.pop(future)
                    callback = self._callbacks.pop(future)
                    if future.status == "error" or isinstance(result, BaseException):
                        exc = result if isinstance(result, BaseException) else result[1]
                        cf_future.set_exception(exc)
                        callback(exc)  # joblib registers it as the task's error
                    else:
                        cf_future.set_result(result)
                        callback(result)
                await asyncio.sleep(0.01)

    return HandoptDaskBackend(client=client)


class _DaskWatch(threading.Thread):
    """Ends a joblib round on Dask when a worker leaves the cluster.

    A finished result lost with a dying worker before it was fetched stops joblib's
    collector for good (the fetch fails inside it), and the round would wait for ever.
    So when a worker disappears, every task of the round is failed with
    :class:`WorkerLost` through its callback (joblib keeps the first outcome of a task,
    so finished ones are unaffected): joblib aborts the round, and the runner retries
    the tasks that were in flight with plain Dask futures, which survive such losses,
    before it starts a new round for the rest.
    """

    def __init__(self, client, par, interval: float = 0.5):
        super().__init__(name="handopt-dask-watch", daemon=True)
        self.client, self.par, self.interval = client, par, interval
        self._stop = threading.Event()
        self.workers = set(client.nthreads())
        self.start()

    def run(self):
        while not self._stop.wait(self.interval):
            try:
                now = set(self.client.nthreads())
            except Exception as exc:  # the scheduler is gone
                now, why = set(), f"lost the dask scheduler ({type(exc).__name__})"
            else:
                why = ""
            lost = self.workers - now
            self.workers |= now
            if lost and not why:
                why = f"dask worker {sorted(lost)[0]} left the cluster"
            if why:
                backend = getattr(self.par, "_backend", None)
                for callback in list(getattr(backend, "all_callbacks", None) or ()):
                    try:
                        callback(WorkerLost(why))
                    except Exception:  # aborting already
                        pass
                return

    def stop(self):
        self._stop.set()


# --------------------------------------------------------------------------- isolated retry
def _retry_dask(idxs, tasks, objects, st, client, on_death):
    # The scheduler already retries a task whose worker died (allowed-failures), but it
    # charges a death to every task assigned to that worker, so an innocent task queued
    # next to the culprit can fail too: those that fail together are retried once more,
    # one at a time, and only a task that fails alone is recorded as failed.
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    def submit(i):
        return client.submit(worker_task, i, tasks[i][0], tasks[i][1], objects, st, pure=False)

    futs = {submit(i): i for i in idxs}
    alone = []
    try:
        for f in as_completed(list(futs), loop=client.loop):
            try:
                yield f.result()
            except KilledWorker:
                alone.append(futs[f])
        for i in alone:
            f = submit(i)
            futs[f] = i
            try:
                yield f.result()
            except KilledWorker:
                on_death(i)
                yield i, dead_rows(*tasks[i])
    finally:
        client.cancel(list(futs))
