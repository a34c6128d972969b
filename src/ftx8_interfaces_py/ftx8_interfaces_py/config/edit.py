"""Editing ROS-2-layout parameter files by key, for sweeps and studies: a full copy of a config
directory with some values changed, every other byte kept.

A parameter is named by a *key* ``<file>:<node>.<section>[.<sub>...].<name>[<i>]``, the file relative
to the config directory and the dotted path inside its ROS 2 layout with ``ros__parameters``
implied, e.g.::

    control.yaml:observer.observer.K_F
    vehicle.yaml:/**.vehicle.mass
    vehicle.yaml:/**.vehicle.J[2]            (one element of a list)

:func:`override_config` writes the copy: an unknown key is a :class:`~.config.ConfigError` naming
the file and the keys present (nothing is ever created), the other files are copied byte for byte,
the edited line keeps its comment. Standard library and PyYAML only.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import re
import shutil
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import yaml

from .loader import ConfigError, load_yaml, parse_yaml

__all__ = ["OverrideKey", "parse_key", "parse_value", "override_config"]

_KEY_RE = re.compile(r"^(?P<file>[^:]+\.ya?ml):(?P<path>.+?)(?:\[(?P<index>-?\d+)\])?$")


@dataclasses.dataclass(frozen=True)
class OverrideKey:
    """A parsed key: ``file`` (relative to the config dir), ``node``, ``path`` below
    ``ros__parameters``, optional list ``index``; ``text`` is the key as written."""

    text: str
    file: str
    node: str
    path: tuple[str, ...]
    index: int | None = None

    @property
    def doc_path(self) -> tuple[str, ...]:
        """Keys from the document root: node, ros__parameters, path..."""
        return (self.node, "ros__parameters") + self.path


def parse_key(key: str) -> OverrideKey:
    """Parse ``<file>:<node>.<section>...<name>[<i>]``; ``ros__parameters`` may be written or left out."""
    if not isinstance(key, str):
        raise ConfigError(f"override key {key!r}: expected a string '<file>:<node>.<section>.<name>'")
    m = _KEY_RE.match(key.strip())
    if m is None:
        raise ConfigError(f"override key {key!r}: expected '<file>.yaml:<node>.<section>[.<sub>].<name>[<i>]', "
                          f"e.g. 'control.yaml:observer.observer.K_F'")
    parts = m.group("path").split(".")
    if len(parts) >= 2 and parts[1] == "ros__parameters":
        del parts[1]
    if len(parts) < 3 or any(not p for p in parts):
        raise ConfigError(f"override key {key!r}: expected '<node>.<section>[.<sub>].<name>' after the file "
                          f"(e.g. 'vehicle.yaml:/**.vehicle.mass')")
    index = m.group("index")
    return OverrideKey(text=key.strip(), file=m.group("file"), node=parts[0], path=tuple(parts[1:]),
                       index=None if index is None else int(index))


def parse_value(text: str):
    """A command-line value read as YAML with the loaders' number rules (``2.6e6`` is a float):
    ``5`` -> 5, ``0.5`` -> 0.5, ``[1, 2, 3]`` -> list, ``true`` -> True; anything else stays a string."""
    try:
        return parse_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"value {text!r}: not a YAML scalar or list ({exc})") from None


def _kind(v) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, (int, float)):
        return "number"
    if isinstance(v, str):
        return "string"
    if isinstance(v, list):
        return "list"
    if isinstance(v, dict):
        return "section"
    return type(v).__name__


def _check_finite(where: str, value) -> None:
    vals = value if isinstance(value, list) else [value]
    for v in vals:
        if isinstance(v, float) and not math.isfinite(v):
            raise ConfigError(f"{where} = {value!r}: must be finite")


def _format_value(value) -> str:
    """YAML text the strict loader reads back to ``value`` (floats in repr form: round trip exact)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        r = repr(value)
        return r if any(c in r for c in ".e") else r + ".0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_format_value(v) for v in value) + "]"
    raise ConfigError(f"value {value!r}: cannot write a {type(value).__name__} to a parameter file")


_LINE_KEY = re.compile(r"""(?P<key>"[^"]*"|'[^']*'|[^\s#:'"][^:#]*?)\s*:(?=\s|$)""")


def _set_in_text(text: str, doc_path: Sequence[str], value_text: str) -> str | None:
    """Replace the value of the block-style key at ``doc_path`` in ``text``, keeping its comment and
    every other line. None when the line is not found in that form (the caller falls back)."""
    lines = text.split("\n")
    stack: list[tuple[int, str]] = []
    target = list(doc_path)
    for i, line in enumerate(lines):
        body = line.lstrip(" ")
        if not body or body.startswith("#"):
            continue
        indent = len(line) - len(body)
        m = _LINE_KEY.match(body)
        if m is None:
            continue
        key = m.group("key")
        if key[:1] in "'\"":
            key = key[1:-1]
        while stack and stack[-1][0] >= indent:
            stack.pop()
        stack.append((indent, key))
        if [k for _, k in stack] != target:
            continue
        rest = body[m.end():]
        lead = len(rest) - len(rest.lstrip(" "))
        rest_val = rest[lead:]
        c = re.search(r"\s#", rest_val)
        old_val = rest_val if c is None else rest_val[:c.start()]
        tail = "" if c is None else rest_val[c.start():]
        if not old_val.strip():
            return None  # a section or a multi-line value: not edited in place
        new_val = value_text.ljust(len(old_val)) if tail else value_text
        lines[i] = line[:indent] + body[:m.end()] + rest[:lead] + new_val + tail
        return "\n".join(lines)
    return None


def _get_container(doc, key: OverrideKey, path_file: Path):
    """(container dict, last name) for ``key`` in ``doc``; ConfigError naming file and key if absent."""
    node = doc
    walked = []
    for name in key.doc_path[:-1]:
        if not isinstance(node, dict) or name not in node:
            present = sorted(node) if isinstance(node, dict) else []
            where = ".".join(walked) or "<top level>"
            raise ConfigError(f"{path_file}: key {key.text!r} does not exist: no {name!r} under {where}; "
                              f"keys there: {present}")
        node = node[name]
        walked.append(name)
    last = key.doc_path[-1]
    if not isinstance(node, dict) or last not in node:
        present = sorted(node) if isinstance(node, dict) else []
        raise ConfigError(f"{path_file}: key {key.text!r} does not exist: no {last!r} under "
                          f"{'.'.join(walked)}; keys there: {present}")
    return node, last


def override_config(config_dir_src, out_dir, overrides: Mapping[str, Any], *,
                    validate: Callable[[Path], None] | None = None) -> Path:
    """Write a full copy of ``config_dir_src`` into ``out_dir`` with the ``overrides`` keys changed.

    ``overrides`` maps keys (see :func:`parse_key`) to new values (numbers, bools, strings or lists;
    a string from a command line is read by :func:`parse_value` first if you want YAML typing). A key
    that does not exist, a value of another kind than the present one (number for a number, list of
    the same length for a list) or a non-finite number is a ConfigError naming the file and the key;
    nothing is created. ``out_dir`` must not exist or be empty; the source is only read. The edited
    line keeps its comment and alignment; if a value is not a one-line block entry the file is
    re-dumped without comments (noted in its first line). ``validate(out_dir)``, if given, then
    checks the copy (``ftx8_sim.study.configs.validate_config_dir`` loads it strictly, every scenario with its files); what it
    raises removes the copy. Returns ``Path(out_dir)``.
    """
    src = Path(config_dir_src)
    out = Path(out_dir)
    if not src.is_dir():
        raise ConfigError(f"{src}: config directory does not exist")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ConfigError(f"{out}: output directory exists and is not empty")
    if out.resolve() == src.resolve():
        raise ConfigError(f"{out}: output directory is the source directory")
    parsed = [(parse_key(k), v) for k, v in overrides.items()]
    # every key and value is checked against the source before anything is written
    by_file: dict[str, list[tuple[OverrideKey, Any]]] = {}
    for key, value in parsed:
        f = src / key.file
        if not f.is_file():
            raise ConfigError(f"{f}: key {key.text!r}: no such parameter file in {src}")
        by_file.setdefault(key.file, []).append((key, value))
    edits: dict[str, str] = {}
    for fname, items in by_file.items():
        path_src = src / fname
        text = path_src.read_text()
        doc = load_yaml(path_src)
        expected = copy.deepcopy(doc)
        for key, value in items:
            where = f"{path_src}: {key.text}"
            if isinstance(value, tuple):
                value = list(value)
            _check_finite(where, value)
            cont, last = _get_container(expected, key, path_src)
            old = cont[last]
            if key.index is not None:
                if not isinstance(old, list):
                    raise ConfigError(f"{where}: [{key.index}] given but the present value {old!r} is not a list")
                if not -len(old) <= key.index < len(old):
                    raise ConfigError(f"{where}: index {key.index} out of range for a list of {len(old)}")
                if _kind(value) != _kind(old[key.index]):
                    raise ConfigError(f"{where} = {value!r}: expected a {_kind(old[key.index])} like the present "
                                      f"{old[key.index]!r}")
                new = list(old)
                new[key.index] = value
            else:
                if _kind(old) == "section":
                    raise ConfigError(f"{where}: is a section ({sorted(old)}), not a value")
                if _kind(value) != _kind(old):
                    raise ConfigError(f"{where} = {value!r}: expected a {_kind(old)} like the present {old!r}")
                if isinstance(old, list) and len(value) != len(old):
                    raise ConfigError(f"{where} = {value!r}: expected a list of {len(old)} like the present {old!r}")
                new = value
            cont[last] = new
            if text is not None:
                text = _set_in_text(text, key.doc_path, _format_value(new))
        if text is None or parse_yaml(text) != expected:
            text = (f"# written by ftx8_interfaces_py.config.edit from {path_src} with {[k.text for k, _ in items]} "
                    f"changed (comments not kept)\n" + yaml.safe_dump(expected, sort_keys=False))
            if parse_yaml(text) != expected:  # pragma: no cover - PyYAML round trip
                raise ConfigError(f"{path_src}: could not write the overridden file faithfully")
        edits[fname] = text
    shutil.copytree(src, out, dirs_exist_ok=True, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    try:
        for fname, text in edits.items():
            (out / fname).write_text(text)
        if validate is not None:
            validate(out)
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)  # it did not exist or was empty: leave nothing behind
        raise
    return out
