"""Message definitions and type hashes from the installed ROS interface files.

rosbag2 (Jazzy) stores, for every topic, a schema of encoding ``ros2msg`` named ``pkg/msg/Type`` whose
data is the type's ``.msg`` text followed, for each nested type (depth first, dependencies of a type
visited in sorted order, each type once), by a line of 80 ``=``, a line ``MSG: pkg/Type`` and that
type's ``.msg`` text (as rosbag2's MCAP storage plugin writes it). The channel carries the type hash
``RIHS01_...`` (REP 2011) that rosidl wrote into the type's ``.json`` file.

The files are looked up under ``<prefix>/share/<pkg>/msg/`` for every prefix in ``AMENT_PREFIX_PATH``
and then ``sys.prefix`` (the pip wheels install them there), so this works on an apt install and in
the venv. Imports the standard library only; ``message_class`` imports the generated Python module.
"""
from __future__ import annotations

import functools
import importlib
import json
import os
import re
import sys
from pathlib import Path

__all__ = ["MsgDefError", "normalize_type", "short_type", "find_interface_file", "msg_text",
           "msg_dependencies", "schema_text", "type_hash", "message_class"]

SEPARATOR = "=" * 80
PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring", "duration", "time"})
_TYPE_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*/(msg/)?[A-Za-z][A-Za-z0-9_]*$")


class MsgDefError(LookupError):
    """A message type is malformed or its interface files are not installed."""


def normalize_type(name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``; anything else is a :class:`MsgDefError`."""
    if not isinstance(name, str) or not _TYPE_RE.match(name):
        raise MsgDefError(f"{name!r} is not a message type name (expected pkg/msg/Type)")
    pkg, *_, typ = name.split("/")
    return f"{pkg}/msg/{typ}"


def short_type(name: str) -> str:
    """``pkg/msg/Type`` -> ``pkg/Type`` (the spelling of ``MSG:`` lines)."""
    pkg, *_, typ = normalize_type(name).split("/")
    return f"{pkg}/{typ}"


def _prefixes() -> list[Path]:
    out = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    out.append(Path(sys.prefix))
    return out


@functools.lru_cache(maxsize=None)
def find_interface_file(name: str, ext: str) -> Path:
    """The installed ``share/<pkg>/msg/<Type>.<ext>`` of ``name``; :class:`MsgDefError` if absent."""
    pkg, _, typ = normalize_type(name).split("/")
    tried = []
    for prefix in _prefixes():
        path = prefix / "share" / pkg / "msg" / f"{typ}.{ext}"
        if path.is_file():
            return path
        tried.append(str(path.parent))
    raise MsgDefError(f"message type {normalize_type(name)} is not installed "
                      f"(no {typ}.{ext} in {', '.join(tried)})")


def msg_text(name: str) -> str:
    """The ``.msg`` text of ``name`` exactly as installed."""
    return find_interface_file(name, "msg").read_text()


def msg_dependencies(name: str) -> list[str]:
    """The non-primitive field types of ``name`` (``pkg/msg/Type``), sorted, each once."""
    pkg = normalize_type(name).split("/")[0]
    deps = set()
    for raw in msg_text(name).splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue  # a constant (TYPE NAME=VALUE)
        ftype = re.sub(r"\[.*\]$", "", tokens[0])
        ftype = re.sub(r"<=\d+$", "", ftype)
        if ftype in PRIMITIVES:
            continue
        if "/" not in ftype:
            ftype = "std_msgs/Header" if ftype == "Header" else f"{pkg}/{ftype}"
        deps.add(normalize_type(ftype))
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def schema_text(name: str) -> str:
    """The ``ros2msg`` schema rosbag2 writes for ``name``: its text plus every nested definition."""
    root = normalize_type(name)
    parts = [msg_text(root)]
    seen = {root}

    def visit(t):
        for dep in msg_dependencies(t):
            if dep in seen:
                continue
            seen.add(dep)
            parts.append(f"\n{SEPARATOR}\nMSG: {short_type(dep)}\n{msg_text(dep)}")
            visit(dep)

    visit(root)
    text = parts[0] + "".join(parts[1:])
    return text


@functools.lru_cache(maxsize=None)
def type_hash(name: str) -> str:
    """The ``RIHS01_...`` hash rosidl wrote for ``name`` (from the installed ``.json``)."""
    full = normalize_type(name)
    path = find_interface_file(full, "json")
    doc = json.loads(path.read_text())
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == full:
            return entry["hash_string"]
    raise MsgDefError(f"{path}: no type hash for {full}")


@functools.lru_cache(maxsize=None)
def message_class(name: str):
    """The generated Python class of ``name`` (imports ``pkg.msg``); :class:`MsgDefError` if absent."""
    pkg, _, typ = normalize_type(name).split("/")
    try:
        module = importlib.import_module(f"{pkg}.msg")
        return getattr(module, typ)
    except (ImportError, AttributeError):
        raise MsgDefError(f"message type {pkg}/msg/{typ} has no Python module installed "
                          f"(cannot import {pkg}.msg.{typ})") from None
