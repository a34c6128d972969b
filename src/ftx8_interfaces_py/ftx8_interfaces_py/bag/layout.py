"""A topic's numeric fields as columns: the CDR layout of one message, applied to all of them at once.

Decoding a bag message by message builds a Python object per field (``mcap_ros2``'s reader: about
50 us for an Odometry, then as much again to make it plain data). The layout of a CDR message
(XCDR1, the ``ros2msg`` definition stored in the bag) is fixed by its definition and by the values
of its length fields (string and sequence lengths) alone. :func:`walk` follows the definition
through one message, as ``mcap_ros2``'s reader does (the same definitions, alignment and types),
and gives the message's plain form (:func:`fmt.to_plain`'s) with every number replaced by a
:class:`Leaf` (its offset and type), and the byte ranges that fix the layout. Every message whose
bytes there are the first message's has its layout, so a field is a column of the topic's
``(N, L)`` byte array (``BagReader.topic_data``), taken with numpy in one step: the same bytes and
conversions as the per-message decoder, so the same values (``series.field_series`` checks the
first and last messages against it and decodes message by message where anything differs).
"""
from __future__ import annotations

import struct

import numpy as np

__all__ = ["Leaf", "LayoutError", "walk", "uniform", "column", "leaves_of"]

#: ros2msg primitive -> (numpy dtype, size); as mcap_ros2 reads them (char = int8, byte = uint8)
_PRIM = {"bool": ("u1", 1), "byte": ("u1", 1), "char": ("i1", 1), "uint8": ("u1", 1), "int8": ("i1", 1),
         "int16": ("<i2", 2), "uint16": ("<u2", 2), "int32": ("<i4", 4), "uint32": ("<u4", 4),
         "int64": ("<i8", 8), "uint64": ("<u8", 8), "float32": ("<f4", 4), "float64": ("<f8", 8)}
_U32 = struct.Struct("<I")


class LayoutError(ValueError):
    """The message cannot be walked here (big-endian, wstring, a missing definition, truncated)."""


class Leaf(float):
    """A number's place in the message: ``offset`` (bytes) and ``prim`` (ros2msg type); as a float,
    its index among the message's numbers (so plain-data code may treat it as a number)."""

    def __new__(cls, index: int, offset: int, prim: str):
        self = super().__new__(cls, index)
        self.index, self.offset, self.prim = index, offset, prim
        return self


def definitions(type_name: str, schema_text: str) -> dict:
    """Name -> message specification of ``type_name``'s concatenated definition, as ``mcap_ros2``
    parses it (with its builtin Time/Duration)."""
    from mcap_ros2._dynamic import TimeDefinition, _for_each_msgdef
    defs = {"builtin_interfaces/Time": TimeDefinition, "builtin_interfaces/Duration": TimeDefinition}

    def add(name, short, msgdef):
        defs[name] = defs[short] = msgdef
    _for_each_msgdef(type_name, schema_text, add)
    return defs


class _Walker:
    def __init__(self, data: bytes, defs: dict):
        if data[:2] != b"\x00\x01":
            raise LayoutError("not little-endian CDR")
        self.b, self.defs, self.at = data, defs, 4
        self.leaves: list[Leaf] = []
        self.fixed: list[tuple[int, int]] = []  # byte ranges that fix the layout

    def align(self, n: int) -> None:
        self.at += (-(self.at - 4)) % n

    def u32(self) -> int:
        self.align(4)
        if self.at + 4 > len(self.b):
            raise LayoutError("truncated")
        (v,) = _U32.unpack_from(self.b, self.at)
        self.fixed.append((self.at, self.at + 4))
        self.at += 4
        return v

    def prim(self, name: str):
        if name == "string":
            n = self.u32()
            if self.at + n > len(self.b):
                raise LayoutError("truncated string")
            self.fixed.append((self.at, self.at + n))
            s = self.b[self.at:self.at + max(n - 1, 0)].decode("utf-8") if n > 1 else ""
            self.at += n
            return s
        if name not in _PRIM:
            raise LayoutError(f"type {name} is not handled")
        dtype, size = _PRIM[name]
        if size > 1:
            self.align(size)
        if self.at + size > len(self.b):
            raise LayoutError("truncated")
        leaf = Leaf(len(self.leaves), self.at, name)
        self.leaves.append(leaf)
        self.at += size
        return leaf

    def message(self, msgdef):
        if not msgdef.fields:
            self.prim("uint8")  # ROS 2 gives an empty message one uint8 member
            self.leaves.pop()
            return {}
        out = {}
        for f in msgdef.fields:
            t = f.type
            if t.is_array:
                n = t.array_size if t.is_fixed_size_array() and t.array_size is not None else self.u32()
                if n > len(self.b):
                    raise LayoutError("sequence longer than the message")
                out[f.name] = [self.field(t) for _ in range(n)]
            else:
                out[f.name] = self.field(t)
        return out

    def field(self, t):
        if t.is_primitive_type():
            return self.prim(t.type)
        d = self.defs.get(f"{t.pkg_name}/{t.type}")
        if d is None:
            raise LayoutError(f"no definition of {t.pkg_name}/{t.type}")
        return self.message(d)


def walk(data: bytes, type_name: str, defs: dict):
    """(plain form with :class:`Leaf` numbers, leaves, layout-fixing byte ranges) of one message."""
    w = _Walker(data, defs)
    root = defs.get(type_name) or defs.get(type_name.replace("/msg/", "/"))
    if root is None:
        raise LayoutError(f"no definition of {type_name}")
    try:
        plain = w.message(root)
    except (UnicodeDecodeError, struct.error, IndexError) as exc:
        raise LayoutError(str(exc)) from None
    return plain, w.leaves, w.fixed


def uniform(rows: np.ndarray, fixed) -> bool:
    """Every row has the first row's bytes in each range of ``fixed``."""
    for a, b in fixed:
        if b > a and not np.all(rows[:, a:b] == rows[0, a:b]):
            return False
    return True


def column(rows: np.ndarray, leaf: Leaf) -> np.ndarray:
    """The leaf's value in every row, as float64 (bool as 0/1, as ``flatten_numeric`` gives it)."""
    dtype, size = _PRIM[leaf.prim]
    v = rows[:, leaf.offset:leaf.offset + size].copy().view(dtype).ravel()
    if leaf.prim == "bool":
        return (v != 0).astype(float)
    return v.astype(float)


def leaves_of(value, leaves) -> list | None:
    """The leaves of a plain value in ``flatten_numeric`` order; None if any element is not a leaf.
    A float that is not a :class:`Leaf` is one converted by code that rebuilds the structure (the
    named view of a labelled array): its value is the leaf's index in ``leaves``."""
    if isinstance(value, Leaf):
        return [value]
    if isinstance(value, float) and value.is_integer() and 0 <= value < len(leaves):
        return [leaves[int(value)]]
    if isinstance(value, (list, dict)):
        out = []
        for v in (value.values() if isinstance(value, dict) else value):
            got = leaves_of(v, leaves)
            if got is None:
                return None
            out += got
        return out
    return None
