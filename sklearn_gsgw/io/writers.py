"""Mesh output: :func:`write_mesh` writes a :class:`~sklearn_gsgw.mesh.TriMesh` to a file.

Formats by suffix (case-insensitive), each read back exactly by :func:`load_mesh`:

=====  =====================================================  ===========================
suffix  encoding (``binary=True`` / ``False``)                  point data
=====  =====================================================  ===========================
.vtk   legacy VTK 4.2 POLYDATA, big-endian binary / ascii     ``SCALARS`` (1-4 components),
                                                              ``FIELD`` arrays (more)
.vtp   VTK XML PolyData, inline base64 / ascii                ``PointData`` DataArrays
.ply   binary little-endian / ascii                           vertex properties
.stl   binary (float32 corners) / ascii                       none
.obj   ascii                                                  none
.off   ascii                                                  none
=====  =====================================================  ===========================

Coordinates and point data are written as float64 (binary STL: float32, as the format
prescribes), ascii numbers with Python's ``repr`` (the shortest text that reads back as the
same float64). The file is written to a temporary file in the same folder, then renamed
over ``path``, so a failed write never leaves part of a file. Every error is a
``ValueError`` starting with the path.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ._space import check_coordinate_system, space_tag
from .vtk_write import write_vtk_legacy, write_vtk_xml

if TYPE_CHECKING:
    from .._trimesh import TriMesh

__all__ = ["SPACE_FORMATS", "WRITE_FORMATS", "write_mesh"]

_POINT_DATA_FORMATS = (".vtk", ".vtp", ".ply")
_PLY_UNSAFE = re.compile(r"[^A-Za-z0-9_]")


def _ascii_rows(values: np.ndarray, prefix: str = "") -> str:
    """One line per row: ``prefix`` and the row's numbers (floats as ``repr``)."""
    return "".join(prefix + " ".join(map(repr, row)) + "\n" for row in values.tolist())


def _signature(space: str | None) -> str:
    """``written by sklearn-gsgw``, and the coordinate system's tag (3D Slicer's)."""
    return "written by sklearn-gsgw" + (f" {space_tag(space)}" if space else "")


def _write_obj(mesh: TriMesh, point_data, binary: bool, where: str,
               space: str | None) -> bytes:
    return (f"# {_signature(space)}\n" + _ascii_rows(mesh.vertices, "v ")
            + _ascii_rows(mesh.faces + 1, "f ")).encode()


def _write_off(mesh: TriMesh, point_data, binary: bool, where: str,
               space: str | None) -> bytes:
    header = f"OFF\n{mesh.n_vertices} {mesh.n_faces} 0\n"
    return (header + _ascii_rows(mesh.vertices) + _ascii_rows(mesh.faces, "3 ")).encode()


def _write_stl(mesh: TriMesh, point_data, binary: bool, where: str,
               space: str | None) -> bytes:
    corners = mesh.vertices[mesh.faces]  # (n, 3, 3)
    scale = np.abs(corners).max(axis=(1, 2))[:, None, None]
    unit = corners / np.where(scale > 0, scale, 1.0)  # no overflow in the cross product
    normals = np.cross(unit[:, 1] - unit[:, 0], unit[:, 2] - unit[:, 0])
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    if binary:
        too_large = np.abs(corners) > np.finfo(np.float32).max
        if too_large.any():
            raise ValueError(f"{where}: coordinates up to {np.abs(corners).max():g} do not fit "
                             "the float32 of a binary STL; write binary=False (exact) or "
                             "another format")
        record = np.zeros(mesh.n_faces, dtype=[("normal", "<f4", (3,)),
                                                ("corners", "<f4", (3, 3)), ("a", "<u2")])
        record["normal"], record["corners"] = normals, corners
        header = f"binary STL {_signature(space)}".encode().ljust(80, b" ")
        return header + np.uint32(mesh.n_faces).astype("<u4").tobytes() + record.tobytes()
    lines = [f"solid mesh{f' {space_tag(space)}' if space else ''}\n"]
    for normal, triangle in zip(normals.tolist(), corners.tolist(), strict=True):
        lines.append(f"facet normal {' '.join(map(repr, normal))}\nouter loop\n")
        lines.extend(f"vertex {' '.join(map(repr, corner))}\n" for corner in triangle)
        lines.append("endloop\nendfacet\n")
    lines.append("endsolid mesh\n")
    return "".join(lines).encode()


def _ply_columns(point_data, where: str) -> dict:
    """Vertex property name -> (m,) values: each array's columns, ``name_0``, ``name_1``,
    ... for an array of several components; in names, every character but the ascii
    letters, digits and ``_`` becomes ``_`` (other PLY readers accept no more)."""
    columns = {}
    for name, values in point_data.items():
        code = _PLY_UNSAFE.sub("_", name)
        keys = [code] if values.shape[1] == 1 else [f"{code}_{k}" for k in
                                                     range(values.shape[1])]
        for k, key in enumerate(keys):
            if key in columns or key in ("x", "y", "z"):
                raise ValueError(f"{where}: point_data[{name!r}] would be the PLY vertex "
                                 f"property {key!r}, which another array or a coordinate "
                                 "already uses; rename it")
            columns[key] = values[:, k]
    return columns


def _write_ply(mesh: TriMesh, point_data, binary: bool, where: str,
               space: str | None) -> bytes:
    columns = {"x": mesh.vertices[:, 0], "y": mesh.vertices[:, 1], "z": mesh.vertices[:, 2],
               **_ply_columns(point_data, where)}
    encoding = "binary_little_endian" if binary else "ascii"
    tag = f"comment {space_tag(space)}\n" if space else ""
    header = (f"ply\nformat {encoding} 1.0\ncomment written by sklearn-gsgw\n{tag}"
              f"element vertex {mesh.n_vertices}\n"
              + "".join(f"property double {key}\n" for key in columns)
              + f"element face {mesh.n_faces}\nproperty list uchar int vertex_indices\n"
              "end_header\n").encode()
    table = np.stack(list(columns.values()), axis=1)
    if not binary:
        faces = np.c_[np.full(mesh.n_faces, 3), mesh.faces]
        return header + (_ascii_rows(table) + _ascii_rows(faces)).encode()
    vertex = np.ascontiguousarray(table, dtype="<f8")
    face = np.zeros(mesh.n_faces, dtype=[("k", "u1"), ("i", "<i4", (3,))])
    face["k"], face["i"] = 3, mesh.faces
    return header + vertex.tobytes() + face.tobytes()


_WRITERS = {
    ".vtk": write_vtk_legacy,
    ".vtp": write_vtk_xml,
    ".ply": _write_ply,
    ".stl": _write_stl,
    ".obj": _write_obj,
    ".off": _write_off,
}
WRITE_FORMATS = tuple(_WRITERS)
#: The formats that hold a coordinate system (3D Slicer's ``SPACE=`` tag).
SPACE_FORMATS = (".vtk", ".vtp", ".stl", ".ply", ".obj")


def write_mesh(mesh: TriMesh, path, *, point_data=None, binary: bool = True,
               coordinate_system: str | None = None) -> Path:
    """Write ``mesh`` to ``path``, the format chosen by the suffix (see the module).

    Parameters
    ----------
    mesh : TriMesh
    path : str or os.PathLike
    point_data : mapping of str to array-like, optional
        Per-vertex arrays of shape (m,) or (m, c), real numbers (written as float64).
    binary : bool, default True
        Binary or ascii encoding, for the formats that have both.
    coordinate_system : {None, "LPS", "RAS"}, default None
        The tag ``SPACE=...`` written where 3D Slicer reads it (:mod:`._space`); None
        writes none. ``.off`` holds none, so a tag is refused for it.

    Returns
    -------
    Path
        ``path``, written.
    """
    path = Path(os.fspath(path))
    where = str(path)
    suffix = path.suffix.lower()
    if suffix not in _WRITERS:
        raise ValueError(f"{where}: cannot write {path.suffix or 'a file without a suffix'!r}; "
                         f"save_mesh writes {', '.join(WRITE_FORMATS)}")
    if not isinstance(binary, (bool, np.bool_)):
        raise ValueError(f"{where}: binary must be True or False, got {binary!r}")
    _check_geometry(mesh, where)
    arrays = _point_data(point_data, mesh.n_vertices, where)
    if arrays and suffix not in _POINT_DATA_FORMATS:
        raise ValueError(f"{where}: {suffix} files hold no point data, so point_data "
                         f"({', '.join(map(repr, arrays))}) would be lost; write "
                         f"{', '.join(_POINT_DATA_FORMATS)} or leave point_data out")
    if suffix in (".vtk", ".vtp") and not binary:
        _check_finite_for_ascii_vtk(arrays, where)
    space = check_coordinate_system(coordinate_system, where)
    if space and suffix not in SPACE_FORMATS:
        raise ValueError(f"{where}: {suffix} files cannot declare a coordinate system, so "
                         f"coordinate_system={space!r} would be lost; write "
                         f"{', '.join(SPACE_FORMATS)} (where 3D Slicer reads it) or leave "
                         "coordinate_system out")
    content = _WRITERS[suffix](mesh, arrays, bool(binary), where, space)
    _write_atomically(path, content, where)
    return path


def _check_geometry(mesh: TriMesh, where: str) -> None:
    if mesh.n_faces == 0 or mesh.n_vertices == 0:
        raise ValueError(f"{where}: the mesh has no {'faces' if mesh.n_vertices else 'vertices'}"
                         ": there is no surface to write")
    bad = ~np.isfinite(mesh.vertices).all(axis=1)
    if bad.any():
        raise ValueError(f"{where}: {int(bad.sum())} vertices have non-finite coordinates "
                         f"(the first is vertex {int(np.argmax(bad))}); refused, as no reader "
                         "could use them")
    if mesh.faces.min() < 0 or mesh.faces.max() >= mesh.n_vertices:
        raise ValueError(f"{where}: faces index vertices outside 0..{mesh.n_vertices - 1}; "
                         "refused, the file would be corrupt")
    if mesh.n_vertices >= 2**31:
        raise ValueError(f"{where}: {mesh.n_vertices} vertices: the formats' 32-bit indices "
                         "cannot number them")


def _point_data(point_data, n_vertices: int, where: str) -> dict:
    """Checked copies: name -> float64 (m, c). Names must be non-empty strings without
    control characters; each array real-valued with m rows."""
    if point_data is None:
        return {}
    if not hasattr(point_data, "items"):
        raise ValueError(f"{where}: point_data must be a mapping of names to arrays, got "
                         f"{type(point_data).__name__}")
    arrays = {}
    for name, values in point_data.items():
        if not isinstance(name, str) or not name or any(ord(c) < 32 or ord(c) == 127
                                                        for c in name):
            raise ValueError(f"{where}: point_data name {name!r}: names must be non-empty "
                             "strings without control characters")
        values = np.asarray(values)
        if values.dtype.kind not in "biuf":
            raise ValueError(f"{where}: point_data[{name!r}] has dtype {values.dtype}; "
                             "point data must be real numbers")
        if values.ndim not in (1, 2) or (values.ndim == 2 and values.shape[1] == 0):
            raise ValueError(f"{where}: point_data[{name!r}] has shape {values.shape}; "
                             "expected (m,) or (m, c) with c >= 1")
        if len(values) != n_vertices:
            raise ValueError(f"{where}: point_data[{name!r}] has {len(values)} rows but the "
                             f"mesh has {n_vertices} vertices")
        arrays[name] = values.reshape(n_vertices, -1).astype(np.float64)
    return arrays


def _check_finite_for_ascii_vtk(arrays: dict, where: str) -> None:
    for name, values in arrays.items():
        if not np.isfinite(values).all():
            raise ValueError(f"{where}: point_data[{name!r}] holds NaN or infinite values, "
                             "which VTK's ascii readers do not read; write binary=True")


def _write_atomically(path: Path, content: bytes, where: str) -> None:
    """Write ``content`` to a new temporary file next to ``path``, then rename it over
    ``path`` (a symbolic link is followed: its target is replaced)."""
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    folder = target.parent
    if not folder.is_dir():
        raise ValueError(f"{where}: the folder {folder} does not exist")
    if target.is_dir():
        raise ValueError(f"{where}: is a directory")
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    while True:
        temporary = folder / f".{target.name}.{secrets.token_hex(6)}.tmp"
        try:
            handle = os.open(temporary, flags, 0o666)
            break
        except FileExistsError:
            continue
        except OSError as exc:
            raise ValueError(f"{where}: cannot write in {folder} "
                             f"({exc.strerror or exc})") from None
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(content)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        if isinstance(exc, OSError):
            raise ValueError(f"{where}: cannot write the file ({exc.strerror or exc})") from None
        raise
