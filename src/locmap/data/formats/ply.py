"""Stanford PLY files (ASCII, binary little and big endian): the vertex element into a PointCloud, and back.

The header starts with ``ply``, then ``format ascii|binary_little_endian|binary_big_endian 1.0``, ``comment``
and ``obj_info`` lines, ``element NAME COUNT`` each followed by its ``property TYPE NAME`` (or ``property list
COUNT_TYPE ITEM_TYPE NAME``) lines, and ``end_header``. Types: char/int8, uchar/uint8, short/int16,
ushort/uint16, int/int32, uint/uint32, float/float32, double/float64. Elements are stored in
header order; the ``vertex`` element must hold x, y and z and no lists. Elements after it (faces) are
ignored; in a binary file an element before it must have fixed-size records.
"""

from __future__ import annotations

import numpy as np

from ...errors import FormatError
from . import pointcloud as pc

__all__ = ["read_ply", "write_ply"]

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_NAMES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int", "u4": "uint",
          "f4": "float", "f8": "double"}  # fmt: skip
_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}


def read_ply(path) -> pc.PointCloud:
    """Read the vertices of a PLY file; FormatError names the file, the line and what was wrong."""
    raw = pc.read_bytes(path)
    order, elements, offset, nlines = _header(path, raw)
    before = [e for e in elements if e["name"] != "vertex"]
    index = next((i for i, e in enumerate(elements) if e["name"] == "vertex"), None)
    if index is None:
        raise FormatError(path, None, "the header declares no vertex element")
    vertex = elements[index]
    before = elements[:index]
    if vertex["lists"]:
        raise FormatError(path, vertex["line"], "list properties in the vertex element are not read")
    for c in "xyz":
        if c not in vertex["names"]:
            raise FormatError(path, vertex["line"], f"the vertex element has no property {c!r}")
    n = vertex["count"]
    if order is None:
        lines, numbers = pc.data_lines(raw, offset, nlines + 1)
        skip = sum(e["count"] for e in before)
        if len(lines) < skip + n:
            raise FormatError(
                path, None, f"the ASCII body has {len(lines)} lines, the header declares {skip + n}"
            )
        dtype = _dtype(vertex, "<")
        values = pc.ascii_rows(path, lines[skip : skip + n], numbers[skip : skip + n], len(dtype.names),
                            " ".join(vertex["names"]))  # fmt: skip
        records = np.empty(n, dtype=dtype)
        for j, name in enumerate(dtype.names):
            records[name] = values[:, j]
    else:
        start = offset
        for e in before:
            if e["lists"]:
                raise FormatError(path, e["line"], f"element {e['name']!r} before vertex has list properties")
            start += e["count"] * _dtype(e, order).itemsize
        dtype = _dtype(vertex, order)
        if len(raw) - start < n * dtype.itemsize:
            raise FormatError(
                path, None, f"the binary body ends before the {n} vertices of {dtype.itemsize} bytes"
            )
        records = np.frombuffer(raw, dtype=dtype, count=n, offset=start)
    xyz = np.column_stack([records[c].astype(np.float64) for c in "xyz"])
    fields = {k: records[k].astype(records[k].dtype.newbyteorder("=")) for k in dtype.names if k not in "xyz"}
    return pc.PointCloud(xyz, fields)


def write_ply(path, points, fields=None, *, binary: bool = False) -> None:
    """Write ``points`` ``(N, 3)`` and optional per-point scalar ``fields`` (name -> ``(N,)``) as the vertex
    element of a PLY file, ASCII or binary little endian, atomically; each field keeps its numpy type."""
    xyz, extra = pc.check_cloud(points, fields)
    columns = {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]}
    for name, v in extra.items():
        if v.ndim != 1:
            raise FormatError(
                path, None, f"field {name!r}: PLY vertex properties are scalars, got shape {v.shape}"
            )
        columns[name] = v if v.dtype.str[1:] in _NAMES else v.astype(np.float64)
    head = [f"ply\nformat {'binary_little_endian' if binary else 'ascii'} 1.0\ncomment written by locmap\n",
            f"element vertex {len(xyz)}\n"]  # fmt: skip
    head += [f"property {_NAMES[v.dtype.str[1:]]} {name}\n" for name, v in columns.items()]
    head.append("end_header\n")
    if binary:
        dt = np.dtype([(name, "<" + v.dtype.str[1:]) for name, v in columns.items()])
        records = np.empty(len(xyz), dtype=dt)
        for name, v in columns.items():
            records[name] = v
        body = records.tobytes()
    else:
        parts = []
        for v in columns.values():
            fmt = "%.17g" if v.dtype == np.float64 else "%.9g" if v.dtype.kind == "f" else "%d"
            parts.append(np.char.mod(fmt, v[:, None]))
        rows = np.concatenate(parts, axis=1).tolist() if len(xyz) else []
        body = "".join(" ".join(r) + "\n" for r in rows).encode()
    pc.write_atomic_bytes(path, "".join(head).encode() + body)


def _header(path, raw: bytes):
    """(byte order or None for ASCII, the elements, the body's byte offset, the header's line count)."""
    order, elements, fmt_seen = None, [], False
    for number, text, pos in pc.header_lines(path, raw, "end_header"):
        parts = text.split()
        if number == 1:
            if text != "ply":
                raise FormatError(path, 1, f"a PLY file starts with 'ply', got {text[:20]!r}")
            continue
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        key = parts[0]
        if key == "end_header":
            if not fmt_seen:
                raise FormatError(path, number, "the header has no format line")
            return order, elements, pos, number
        if key == "format":
            if len(parts) != 3 or parts[1] not in _FORMATS:
                raise FormatError(path, number, f"format must be one of {', '.join(_FORMATS)}, got {text!r}")
            order, fmt_seen = _FORMATS[parts[1]], True
        elif key == "element":
            if len(parts) != 3 or not parts[2].isdigit():
                raise FormatError(path, number, f"expected 'element NAME COUNT', got {text!r}")
            elements.append({"name": parts[1], "count": int(parts[2]), "names": [], "types": [], "lists": [],
                             "line": number})  # fmt: skip
        elif key == "property":
            _property(path, number, parts, elements)
        else:
            raise FormatError(path, number, f"unknown header keyword {key!r}")


def _property(path, number, parts, elements):
    if not elements:
        raise FormatError(path, number, "a property before any element")
    e = elements[-1]
    if len(parts) == 5 and parts[1] == "list":
        if parts[2] not in _TYPES or parts[3] not in _TYPES:
            raise FormatError(path, number, f"unknown list types {parts[2]!r}, {parts[3]!r}")
        e["lists"].append(parts[4])
    elif len(parts) == 3 and parts[1] in _TYPES:
        if parts[2] in e["names"]:
            raise FormatError(path, number, f"property {parts[2]!r} appears twice in element {e['name']!r}")
        e["names"].append(parts[2])
        e["types"].append(_TYPES[parts[1]])
    else:
        raise FormatError(
            path, number, f"expected 'property TYPE NAME' with a PLY type, got {' '.join(parts)!r}"
        )


def _dtype(element, order: str) -> np.dtype:
    return np.dtype([(n, order + t) for n, t in zip(element["names"], element["types"], strict=True)])
