"""Strict parameter loading shared by every ftx8 block.

Parameters are frozen dataclasses whose fields each carry a unit, a one-line meaning and bounds
(``param(...)``). Files use the ROS 2 parameter-file layout::

    node_name:            # or "/**" for values every node shares
      ros__parameters:
        section:          # nested dicts become dotted ROS parameter names
          key: value

so the same YAML feeds ``--ros-args --params-file`` later. Loading is strict: an unknown key, a
missing key, a wrong type or an out-of-range value raises :class:`ConfigError` naming the file, the
key, the value and the bound. Cross-parameter rules live in a dataclass's ``validate()`` method,
called after the fields are checked.

This module imports only the standard library, numpy and PyYAML (never rclpy).
"""
from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path
from typing import Any, Mapping

import yaml

import re


class _Loader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """Safe loader (libyaml's C parser when PyYAML has it, about 10x faster) that also reads floats
    written without a dot or exponent sign, like ``2.6e6`` or ``1e-3``, as numbers: YAML 1.1 (PyYAML)
    would make them strings, while ROS 2's parameter parser and YAML 1.2 read them as floats."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                 |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                 |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                 |[-+]?\.(?:inf|Inf|INF)
                 |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))

__all__ = [
    "ConfigError",
    "param",
    "from_dict",
    "to_dict",
    "load_yaml",
    "node_params",
    "load_section",
    "describe",
    "with_overrides",
    "parse_yaml",
    "DuplicateKeyError",
    "default_config_dir",
]


class ConfigError(ValueError):
    """A parameter file or value is invalid. The message names file, key, value and bound."""


def param(unit: str, doc: str, *, gt=None, ge=None, lt=None, le=None, length=None,
          choices=None, default=dataclasses.MISSING):
    """Declare a parameter field: ``unit`` (SI, '-' for none), a one-line ``doc`` and bounds.

    Bounds apply to a scalar or to every element of a tuple; ``length`` fixes a tuple's length;
    ``choices`` restricts a string. No default means the key is required in the file.
    """
    meta = dict(unit=unit, doc=doc, gt=gt, ge=ge, lt=lt, le=le, length=length, choices=choices)
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _bound_error(where: str, value, op: str, bound) -> ConfigError:
    return ConfigError(f"{where} = {value!r}: must be {op} {bound}")


def _check_scalar(where: str, value, meta: Mapping[str, Any]) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where} = {value!r}: must be a finite number")
    for key, op, ok in (("gt", ">", lambda v, b: v > b), ("ge", ">=", lambda v, b: v >= b),
                        ("lt", "<", lambda v, b: v < b), ("le", "<=", lambda v, b: v <= b)):
        bound = meta.get(key)
        if bound is not None and not ok(value, bound):
            raise _bound_error(where, value, op, bound)


def _coerce(where: str, tp, value, meta: Mapping[str, Any]):
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where} = {value!r}: expected a mapping of {tp.__name__} keys")
        return _from_mapping(tp, value, where)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} = {value!r}: expected a number (float)")
        value = float(value)
        _check_scalar(where, value, meta)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} = {value!r}: expected an integer")
        _check_scalar(where, value, meta)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} = {value!r}: expected true or false")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} = {value!r}: expected a string")
        choices = meta.get("choices")
        if choices is not None and value not in choices:
            raise ConfigError(f"{where} = {value!r}: must be one of {list(choices)}")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        elem = args[0] if args else float
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} = {value!r}: expected a list")
        length = meta.get("length")
        if length is not None and len(value) != length:
            raise ConfigError(f"{where} = {value!r}: expected a list of length {length}, got {len(value)}")
        return tuple(_coerce(f"{where}[{i}]", elem, v, meta) for i, v in enumerate(value))
    raise TypeError(f"unsupported parameter type {tp!r} at {where}")


def _from_mapping(cls, data: Mapping[str, Any], where: str):
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; known keys are {sorted(fields)}")
    kwargs = {}
    for name, f in fields.items():
        key_where = f"{where}.{name}"
        if name not in data:
            if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING:
                continue
            raise ConfigError(f"{key_where}: missing key ({f.metadata.get('doc', '')}, "
                              f"unit {f.metadata.get('unit', '?')})")
        kwargs[name] = _coerce(key_where, hints[name], data[name], f.metadata)
    obj = cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if validate is not None:
        try:
            validate()
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    return obj


def default_config_dir(package: str) -> Path:
    """The directory of ``vehicle.yaml``, ``control.yaml``, ... that a node or a script reads by default.

    Editable (the package imported from ``src/<package>/<package>/`` of a checkout): the
    repository's ``config/``. Installed: ``share/<package>/config`` found through the ament package
    index (``ament_index_python``, ``AMENT_PREFIX_PATH``), or under ``sys.prefix`` when the index does
    not list the package (a plain pip install into a venv). Raises :class:`ConfigError` when none
    exists.
    """
    import importlib.util
    import sys
    spec = importlib.util.find_spec(package)
    if spec is not None and spec.origin is not None:
        src = Path(spec.origin).resolve().parents[2]
        if src.name == "src" and (src.parent / "config" / "vehicle.yaml").is_file():
            return src.parent / "config"
    tried = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            share = Path(get_package_share_directory(package)) / "config"
            if share.is_dir():
                return share
            tried.append(str(share))
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    share = Path(sys.prefix) / "share" / package / "config"
    if share.is_dir():
        return share
    tried.append(str(share))
    raise ConfigError(f"no config directory of {package}: not a source checkout and none installed "
                      f"(tried {tried}); give config_dir")


def from_dict(cls, data: Mapping[str, Any], where: str = "<dict>"):
    """Build dataclass ``cls`` from ``data`` strictly; ``where`` prefixes every error message."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    return _from_mapping(cls, data, where)


def to_dict(obj) -> dict:
    """Inverse of :func:`from_dict` (tuples become lists), for writing files or ROS parameters."""
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            v = to_dict(v)
        elif isinstance(v, tuple):
            v = list(v)
        out[f.name] = v
    return out


class DuplicateKeyError(yaml.YAMLError):
    """A mapping holds the same key twice (PyYAML would silently keep the last). ``path``: the
    dotted key from the document root; ``line`` / ``first_line``: 1-based lines of the repeat and of
    the first occurrence."""

    def __init__(self, path: str, line: int, first_line: int):
        super().__init__(f"line {line}: duplicate key {path} (first given at line {first_line})")
        self.path, self.line, self.first_line = path, line, first_line


def _check_duplicates(node, path: str = "") -> None:
    """Walk a composed YAML node tree; raise :class:`DuplicateKeyError` at the first repeated key."""
    if isinstance(node, yaml.MappingNode):
        seen: dict = {}
        for key_node, value_node in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # '<<' merge keys: YAML's own override rule
                continue
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else repr(key_node.value)
            full = f"{path}.{key}" if path else str(key)
            line = key_node.start_mark.line + 1
            if key in seen:
                raise DuplicateKeyError(full, line, seen[key])
            seen[key] = line
            _check_duplicates(value_node, full)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _check_duplicates(item, f"{path}[{i}]")


def parse_yaml(text: str):
    """YAML text to Python values with the loader every ftx8 file is read with (``2.6e6`` is a
    float, as ROS 2 reads it). The one YAML parser of the repository: a syntax error raises
    ``yaml.YAMLError``, a key given twice in one mapping :class:`DuplicateKeyError` (a
    ``yaml.YAMLError`` naming the dotted key and both lines) instead of the last one silently winning."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_duplicates(node)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def load_yaml(path) -> dict:
    """Read a YAML file; a missing file or a syntax error is a :class:`ConfigError` naming it."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read parameter file ({exc.strerror})") from None
    try:
        doc = parse_yaml(text)
    except DuplicateKeyError as exc:
        raise ConfigError(f"{path}:{exc.line}: duplicate key {exc.path} (first given at line "
                          f"{exc.first_line}); remove one of them") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: invalid YAML: {exc}") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level (node_name: ros__parameters: ...)")
    return doc


def node_params(path, node: str = "/**") -> dict:
    """The ``ros__parameters`` of ``node`` in ``path``, laid over those of ``/**`` (ROS 2 semantics)."""
    doc = load_yaml(path)
    merged: dict = {}
    found = False
    for name in ("/**", node) if node != "/**" else ("/**",):
        if name in doc:
            entry = doc[name]
            if not isinstance(entry, dict) or "ros__parameters" not in entry:
                raise ConfigError(f"{path}: {name}: expected a 'ros__parameters' mapping")
            merged.update(entry["ros__parameters"] or {})
            found = True
    if not found:
        raise ConfigError(f"{path}: no parameters for node {node!r}; nodes in file: {sorted(doc)}")
    return merged


def load_section(path, cls, section: str, node: str = "/**"):
    """Load ``section`` of ``node``'s parameters in ``path`` as dataclass ``cls``, strictly."""
    params = node_params(path, node)
    if section not in params:
        raise ConfigError(f"{path}: {node}.ros__parameters: missing section {section!r}; "
                          f"sections present: {sorted(params)}")
    return from_dict(cls, params[section], where=f"{path}: {section}")


def describe(cls, prefix: str = "") -> list[dict]:
    """Flat list of parameter descriptors (dotted name, type, unit, doc, bounds) for ROS declaration."""
    rows = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        name = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(tp):
            rows.extend(describe(tp, prefix=name + "."))
        else:
            rows.append(dict(name=name, type=tp, **f.metadata))
    return rows


def with_overrides(obj, where: str = "<override>", **changes):
    """``dataclasses.replace`` that re-runs the strict checks on the result."""
    data = to_dict(obj)
    data.update({k: (to_dict(v) if dataclasses.is_dataclass(v) else v) for k, v in changes.items()})
    return from_dict(type(obj), data, where=where)
