"""Safe YAML reading that remembers where every key came from.

Only YAML's safe constructors are used (no ``!!python/...`` tags); duplicate keys are
errors; every mapping key and sequence item gets its source line so that validation
errors can say ``file:line: key: what was expected``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import yaml

__all__ = ["YamlError", "Located", "load_yaml", "dotted", "DEFAULT_MAX_BYTES"]

DEFAULT_MAX_BYTES = 1 << 20  # 1 MiB: configs and object files are small


class YamlError(ValueError):
    """Unreadable or malformed YAML; ``str()`` is one line naming file and line."""


@dataclass
class Located:
    """Parsed YAML data plus the line (1-based) of every key path.

    ``lines[("resolution", "joint_samples")]`` is the line of that key; list items are
    addressed by integer index. ``line_of(path)`` falls back to the nearest parent.
    """

    data: object
    path: str
    lines: dict = field(default_factory=dict)

    def line_of(self, keys) -> int:
        keys = tuple(keys)
        while keys:
            if keys in self.lines:
                return self.lines[keys]
            keys = keys[:-1]
        return self.lines.get((), 1)


def dotted(path) -> str:
    """A key path as errors name it: ``resolution.commands``, ``objects[1].file``."""
    out = ""
    for k in path:
        out += f"[{k}]" if isinstance(k, int) and not isinstance(k, bool) else f".{k}"
    return out.lstrip(".") or "(top level)"


class _Loader(yaml.SafeLoader):
    pass


_PLAIN_TAGS = {"tag:yaml.org,2002:map", "tag:yaml.org,2002:seq", "tag:yaml.org,2002:omap"}


def _construct(loader: _Loader, node, path, lines):
    lines.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)) and node.tag not in _PLAIN_TAGS:
        # safe_load would refuse these; building containers ourselves must refuse them too
        raise YamlError(f"line {node.start_mark.line + 1}: tag {node.tag!r} is not allowed")
    if isinstance(node, yaml.MappingNode):
        loader.flatten_mapping(node)
        out = {}
        for knode, vnode in node.value:
            key = loader.construct_object(knode, deep=True)
            if isinstance(key, (list, dict)):
                raise YamlError(f"line {knode.start_mark.line + 1}: mapping keys must be scalars")
            if key in out:
                raise YamlError(f"line {knode.start_mark.line + 1}: {dotted(path + (key,))}: duplicate key {key!r}")
            sub = path + (key,)
            lines[sub] = knode.start_mark.line + 1
            out[key] = _construct(loader, vnode, sub, lines)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_construct(loader, v, path + (i,), lines) for i, v in enumerate(node.value)]
    return loader.construct_object(node, deep=True)


def load_yaml(path, max_bytes: int = DEFAULT_MAX_BYTES, text: str | None = None) -> Located:
    """Read ``path`` (or ``text`` if given) with the safe loader.

    Raises
    ------
    YamlError
        File missing, too large, not UTF-8, malformed YAML, unsafe tag or duplicate key;
        the message is ``"<path>:<line>: <reason>"`` on one line.
    """
    path = os.fspath(path)
    if text is None:
        try:
            size = os.path.getsize(path)
        except OSError as exc:
            raise YamlError(f"{path}: cannot read: {exc.strerror or exc}") from None
        if size > max_bytes:
            raise YamlError(f"{path}: file is {size} bytes, over the {max_bytes}-byte limit")
        try:
            with open(path, "rb") as fh:
                text = fh.read().decode("utf-8")
        except UnicodeDecodeError:
            raise YamlError(f"{path}: not UTF-8 text") from None
        except OSError as exc:
            raise YamlError(f"{path}: cannot read: {exc.strerror or exc}") from None
    lines: dict = {}
    try:
        loader = _Loader(text)
        try:
            node = loader.get_single_node()
            data = None if node is None else _construct(loader, node, (), lines)
        finally:
            loader.dispose()
    except YamlError as exc:
        raise YamlError(f"{path}:{str(exc).removeprefix('line ')}") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else 1
        reason = " ".join(str(exc.problem or exc.context or "malformed YAML").split())
        raise YamlError(f"{path}:{line}: malformed YAML: {reason}") from None
    except yaml.YAMLError as exc:
        raise YamlError(f"{path}: malformed YAML: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise YamlError(f"{path}: YAML nested too deeply") from None
    return Located(data=data, path=path, lines=lines)
