"""Mesh input and output: :func:`load_mesh` reads files, :func:`as_mesh` coerces anything
mesh-like, :func:`save_mesh` writes a mesh (with point data and the coordinate system it is
in), :func:`load_point_data` reads the point data of a VTK file back and
:func:`read_coordinate_system` the coordinate system a file declares (3D Slicer's
``SPACE=LPS`` or ``SPACE=RAS``).

This is the single coercion point of the library: every estimator that accepts
meshes calls :func:`as_mesh` on each item, then :func:`sklearn_gsgw.mesh.check_mesh`.

=========================  ==========================================================
extension                  reader
=========================  ==========================================================
``.stl`` (ascii, binary)   :mod:`.stl`; exact duplicate corners merged
``.obj``                   :mod:`.obj` (polygons fan-triangulated)
``.off``                   :mod:`.off` (polygons fan-triangulated)
``.ply``                   :mod:`.ply` (ascii, binary little/big endian)
``.vtk`` (POLYDATA)        :mod:`.vtk_legacy` (ascii, binary; file versions 4.2 and 5.1)
``.vtp``                   :mod:`.vtk_xml` (ascii, base64, zlib/lzma, appended raw)
``.iv`` (VRML 1.0)         :mod:`.inventor`
=========================  ==========================================================

Every reader is plain Python and numpy (no reader can crash the interpreter), compares
each count a file declares with the data it holds before allocating from it, and raises
a ``ValueError`` whose message starts with the file's path, as given.

The module is longer than 500 lines for its docstrings (the contracts and Examples of the
five entry points, more than half of it); its code, under 240 lines, is the one coercion
point the package reads meshes through.
"""

from __future__ import annotations

import errno
import os
import stat
from numbers import Integral
from pathlib import Path

import numpy as np

from .._trimesh import TriMesh
from ._polygons import fan_triangulate
from ._sniff import guess_format
from ._space import COORDINATE_SYSTEMS, system_in_comments, system_in_field, system_in_text
from .inventor import read_inventor
from .obj import read_obj, read_obj_comment
from .off import read_off
from .ply import read_ply, read_ply_comments
from .stl import read_stl, read_stl_header
from .vtk_legacy import read_vtk_legacy, read_vtk_legacy_point_data, read_vtk_legacy_title
from .vtk_xml import (
    DEFAULT_MAX_INFLATED_BYTES,
    read_vtk_xml,
    read_vtk_xml_point_data,
    read_vtk_xml_space,
)
from .writers import SPACE_FORMATS, WRITE_FORMATS, write_mesh

__all__ = ["MeshFileNotFoundError", "as_mesh", "load_mesh", "load_point_data", "save_mesh",
           "read_coordinate_system", "SUPPORTED_FORMATS", "WRITE_FORMATS", "SPACE_FORMATS",
           "COORDINATE_SYSTEMS", "DEFAULT_MAX_INFLATED_BYTES"]


class MeshFileNotFoundError(FileNotFoundError, ValueError):
    """A mesh path that does not exist (both a FileNotFoundError and a ValueError).

    See Also
    --------
    load_mesh : Raises it for a missing file or a broken symbolic link.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from sklearn_gsgw.io import MeshFileNotFoundError, load_mesh
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     try:
    ...         load_mesh(Path(folder) / "missing.ply")
    ...     except MeshFileNotFoundError as error:
    ...         print(str(error).endswith("missing.ply: no such file"),
    ...               isinstance(error, FileNotFoundError), isinstance(error, ValueError))
    True True True
    """


# extension -> reader(file bytes, name) -> (vertices, faces)
_READERS = {
    ".stl": read_stl,
    ".obj": read_obj,
    ".off": read_off,
    ".ply": read_ply,
    ".vtk": read_vtk_legacy,
    ".vtp": read_vtk_xml,
    ".iv": read_inventor,
}
SUPPORTED_FORMATS = tuple(_READERS)

# extension -> (the text or field that may declare the system: reader(file bytes, name),
# the rule that finds the system in it)
_DECLARATIONS = {
    ".vtk": (read_vtk_legacy_title, system_in_text),
    ".vtp": (read_vtk_xml_space, system_in_field),
    ".stl": (read_stl_header, system_in_text),
    ".ply": (read_ply_comments, system_in_comments),
    ".obj": (read_obj_comment, system_in_text),
}


def load_mesh(path, *, name: str | None = None,
              max_inflated_bytes: int | None = DEFAULT_MAX_INFLATED_BYTES) -> TriMesh:
    """Read a triangle mesh file.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.stl``, ``.obj``, ``.off``, ``.ply``, ``.vtk`` (legacy POLYDATA),
        ``.vtp`` or ``.iv`` file; the extension (case-insensitive) picks the reader.
    name : str, optional
        The mesh's name; by default the file's base name.
    max_inflated_bytes : int or None, default 1 GiB (``DEFAULT_MAX_INFLATED_BYTES``)
        The most bytes the compressed arrays of a ``.vtp`` file may inflate to, checked
        before anything is inflated; None lifts this cap. Whatever it is, the geometry
        arrays may inflate to at most ``MAX_FILE_INFLATION`` (100) times the file's size.
        Other formats are not compressed.

    Returns
    -------
    TriMesh
        float64 vertices (m, 3), int64 faces (n, 3) (polygons fan-triangulated,
        triangle strips converted), named ``name`` or after the file's base name. The mesh is
        returned as read: run :func:`sklearn_gsgw.mesh.check_mesh` to validate it.

    Raises
    ------
    ValueError
        Starting with the path as given (two files of one base name in different folders
        are told apart), for an unknown extension or an unreadable, truncated or
        malformed file. A missing file raises :class:`MeshFileNotFoundError`, which
        is both a ``FileNotFoundError`` and a ``ValueError``; so is a symbolic link
        whose target is missing. A symbolic link loop is a ``ValueError`` that says so.
        Running out of memory (``MemoryError``, ``OverflowError``) while reading becomes a
        ``ValueError`` naming the file and its size. A file refused whose content looks like
        another format (a PLY file named ``.stl``) has that said at the end of the message.

    See Also
    --------
    save_mesh : Writes a mesh, with point data.
    as_mesh : Reads a path, or coerces an in-memory mesh.
    sklearn_gsgw.mesh.check_mesh : Validates (and optionally repairs) what was read.

    Examples
    --------
    A mesh written and read back, in a temporary folder; binary VTK keeps every float64
    coordinate:

    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.io import load_mesh, save_mesh
    >>> mesh = make_icosphere(1)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = save_mesh(mesh, Path(folder) / "ball.vtk")
    ...     ball = load_mesh(path)
    ...     capitate = load_mesh(path, name="left capitate")
    >>> ball
    TriMesh(name='ball.vtk', n_vertices=42, n_faces=80)
    >>> np.array_equal(ball.vertices, mesh.vertices), np.array_equal(ball.faces, mesh.faces)
    (True, True)
    >>> capitate.name
    'left capitate'
    """
    path = Path(os.fspath(path))
    where = str(path)  # for the messages; the mesh is named after the base name
    _check_max_inflated_bytes(max_inflated_bytes)
    suffix = path.suffix.lower()
    if suffix not in _READERS:
        known = ", ".join(SUPPORTED_FORMATS)
        raise ValueError(f"{where}: unknown mesh format {path.suffix or '(none)'!r}; "
                         f"supported: {known}")
    data = _read_bytes(path, where)
    try:
        with np.errstate(invalid="ignore"):  # a signaling NaN in a file; validation reports it
            options = {"max_inflated_bytes": max_inflated_bytes} if suffix == ".vtp" else {}
            vertices, faces = _READERS[suffix](data, where, **options)
            return TriMesh(vertices, faces, path.name if name is None else name)
    except (MemoryError, OverflowError) as exc:
        raise _out_of_memory(where, data, exc) from None
    except ValueError as exc:
        raise _with_format_guess(exc, data, suffix) from None


def _with_format_guess(exc: ValueError, data: bytes, suffix: str) -> ValueError:
    """``exc``, with what the content looks like when that is another format."""
    guess = guess_format(data)
    if guess is None or guess[0] == suffix:
        return exc
    return ValueError(f"{exc}; its content looks like {guess[1]} file: rename it "
                      f"{guess[0]} if it is one")


def load_point_data(path, *,
                    max_inflated_bytes: int | None = DEFAULT_MAX_INFLATED_BYTES) -> dict:
    """Read the per-vertex arrays of a ``.vtk`` (legacy POLYDATA) or ``.vtp`` file.

    The arrays :func:`save_mesh` writes come back under their names, with their values
    (exactly from binary files; ascii files hold what ``repr`` printed, which reads back as
    the same float64). Files written by VTK, 3D Slicer or ParaView are read too.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.vtk`` or ``.vtp`` file.
    max_inflated_bytes : int or None, default 1 GiB
        As for :func:`load_mesh`; point data arrays count against it, not against
        ``MAX_FILE_INFLATION`` (a constant array compresses far more than geometry).

    Returns
    -------
    dict of str to ndarray
        Array name -> values of shape (m,) for one component or (m, c), in file order,
        as stored (float or integer), m the file's number of points. Legacy VTK names are
        decoded from VTK's ``%XX`` encoding (``effect%20mm`` -> ``"effect mm"``); the arrays
        of ``SCALARS``, ``VECTORS``, ``NORMALS``, ``TEXTURE_COORDINATES``, ``TENSORS``,
        ``COLOR_SCALARS``, ``GLOBAL_IDS``, ``PEDIGREE_IDS`` and ``FIELD`` sections are read,
        ``CELL_DATA`` is skipped. Empty when the file has no point data.

    Raises
    ------
    ValueError
        Starting with the path, as for :func:`load_mesh`: another format, an unreadable or
        malformed file, two arrays of one name.

    See Also
    --------
    save_mesh : Writes the arrays.
    load_mesh : Reads the geometry.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.io import load_point_data, save_mesh
    >>> mesh = make_icosphere(1)
    >>> height, normal = mesh.vertices[:, 2], mesh.vertices
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = save_mesh(mesh, Path(folder) / "ball.vtp",
    ...                      point_data={"height mm": height, "normal": normal})
    ...     data = load_point_data(path)
    >>> {name: values.shape for name, values in data.items()}
    {'height mm': (42,), 'normal': (42, 3)}
    >>> np.array_equal(data["height mm"], height)
    True
    """
    path = Path(os.fspath(path))
    where = str(path)
    _check_max_inflated_bytes(max_inflated_bytes)
    suffix = path.suffix.lower()
    if suffix not in (".vtk", ".vtp"):
        raise ValueError(f"{where}: load_point_data reads .vtk and .vtp files, not "
                         f"{path.suffix or '(none)'!r}")
    data = _read_bytes(path, where)
    try:
        with np.errstate(invalid="ignore"):
            if suffix == ".vtp":
                return read_vtk_xml_point_data(data, where,
                                               max_inflated_bytes=max_inflated_bytes)
            return read_vtk_legacy_point_data(data, where)
    except (MemoryError, OverflowError) as exc:
        raise _out_of_memory(where, data, exc) from None


def read_coordinate_system(path) -> str | None:
    """The anatomical coordinate system a mesh file declares, as 3D Slicer reads it.

    3D Slicer writes the tag ``SPACE=LPS`` (its default since 4.11) or ``SPACE=RAS`` into
    its model files. RAS and LPS differ by ``(x, y, z) -> (-x, -y, z)``, a half turn about
    the superior axis: a mesh read in the wrong one lies turned beside its bones. The tag
    is read from where Slicer puts it, by Slicer's rules (``SPACE=RAS`` anywhere in the
    text gives RAS, else ``SPACE=LPS`` gives LPS):

    - ``.vtk``: the title (second) line, its first 255 characters;
    - ``.vtp``: the first value of the ``String`` array ``SPACE`` of the dataset's
      ``FieldData`` (a value containing ``RAS`` or ``LPS``);
    - ``.stl``: the header (binary: the 80 bytes up to the first NUL; ascii: the names
      after ``solid``);
    - ``.ply``: the header's ``comment`` lines, the first that declares one;
    - ``.obj``: the comment lines that open the file.

    ``.off`` and ``.iv`` files cannot declare one. Only the header is read; the
    vertices are never changed by the tag (:func:`load_mesh` returns them as stored).

    Parameters
    ----------
    path : str or os.PathLike
        A mesh file of :data:`SUPPORTED_FORMATS`.

    Returns
    -------
    {"LPS", "RAS"} or None
        None when the file declares none (3D Slicer then assumes LPS).

    Raises
    ------
    ValueError
        Starting with the path, as for :func:`load_mesh`: an unknown extension, a missing
        or unreadable file, a header that is not the format's (for ``.vtk``, ``.vtp``,
        ``.stl`` and ``.ply``; the data after it are not read).

    See Also
    --------
    save_mesh : Writes the tag, with ``coordinate_system=``.
    load_mesh : Reads the vertices and faces.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.io import read_coordinate_system, save_mesh
    >>> mesh = make_icosphere(1)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     tagged = save_mesh(mesh, Path(folder) / "ball.vtk", coordinate_system="RAS")
    ...     plain = save_mesh(mesh, Path(folder) / "ball.ply")
    ...     print(read_coordinate_system(tagged), read_coordinate_system(plain))
    ...     print(tagged.read_bytes().splitlines()[1].decode())  # the title line
    RAS None
    icosphere1 written by sklearn-gsgw SPACE=RAS
    """
    path = Path(os.fspath(path))
    where = str(path)
    suffix = path.suffix.lower()
    if suffix not in _READERS:
        raise ValueError(f"{where}: unknown mesh format {path.suffix or '(none)'!r}; "
                         f"supported: {', '.join(SUPPORTED_FORMATS)}")
    if suffix not in _DECLARATIONS:
        _check_path(path, where)
        return None
    data = _read_bytes(path, where)
    header, rule = _DECLARATIONS[suffix]
    try:
        return rule(header(data, where))
    except (MemoryError, OverflowError) as exc:
        raise _out_of_memory(where, data, exc) from None
    except ValueError as exc:
        raise _with_format_guess(exc, data, suffix) from None


def save_mesh(mesh, path, *, point_data=None, binary: bool = True,
              coordinate_system: str | None = None) -> Path:
    """Write a mesh, with per-vertex arrays where the format holds them.

    Parameters
    ----------
    mesh : TriMesh or anything :func:`as_mesh` accepts
        The mesh to write (a path is read first: ``save_mesh("a.iv", "a.vtp")`` converts).
    path : str or os.PathLike
        The file to write; its suffix (case-insensitive) picks the format: ``.vtk`` (legacy
        VTK 4.2 POLYDATA, as 3D Slicer and ParaView read it), ``.vtp`` (VTK XML PolyData),
        ``.ply``, ``.stl``, ``.obj`` or ``.off``. An existing file is replaced.
    point_data : mapping of str to array-like, optional
        Per-vertex arrays, each of shape (m,) or (m, c) for the mesh's m vertices, of real
        numbers (written as float64), e.g. ``{"effect_mm": d, "p": p, "modes": phi}``.
        Written as ``SCALARS`` (1 to 4 components) or ``FIELD`` arrays in ``.vtk``, as
        ``PointData`` arrays in ``.vtp`` and as vertex properties in ``.ply`` (``name_0``,
        ``name_1``, ... for several components). ``.stl``, ``.obj`` and ``.off`` hold no
        point data, so a non-empty ``point_data`` is refused for them.
    binary : bool, default True
        Binary or ascii encoding for ``.vtk``, ``.vtp``, ``.ply`` and ``.stl``; ``.obj``
        and ``.off`` are always ascii. Ascii numbers are printed with ``repr`` (read back
        as the same float64); a binary STL holds float32 corners.
    coordinate_system : {None, "LPS", "RAS"}, default None
        The anatomical coordinate system the file declares, written as 3D Slicer writes
        it and reads it (see :func:`read_coordinate_system`): ``SPACE=RAS`` at the end of
        the ``.vtk`` title line, the ``String`` array ``SPACE`` in the ``.vtp``
        ``FieldData``, ``SPACE=RAS`` in the ``.stl`` header (ascii: on the ``solid`` line),
        a ``comment SPACE=RAS`` line in the ``.ply`` header and on the first comment line
        of the ``.obj``. A declaration, not a conversion: the vertices are written as
        they are. None declares none (3D Slicer then assumes LPS). ``.off`` cannot hold
        one, so a system is refused for it.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        Starting with the path: an unknown suffix, a mesh with no faces, non-finite
        vertices or face indices out of range, a point data array of the wrong length,
        shape or type (named), point data for a format without it, non-finite point data
        in an ascii VTK file (VTK's ascii readers do not read them), a coordinate system
        other than None, ``"LPS"`` or ``"RAS"``, or one for ``.off``, a missing folder or a
        failed write. The file is written to a temporary file in the same folder and renamed
        over ``path``, so a failed write leaves no partial file. The inputs are not modified.

    See Also
    --------
    load_mesh : Reads the mesh back.
    load_point_data : Reads the point data of a ``.vtk`` or ``.vtp`` file back.
    read_coordinate_system : Reads the coordinate system back.

    Examples
    --------
    A map of per-vertex values for 3D Slicer or ParaView, and a conversion to STL (which
    holds no point data, and single-precision corners):

    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.io import load_mesh, save_mesh
    >>> mesh = make_icosphere(1)
    >>> height = mesh.vertices[:, 2]
    >>> folder = tempfile.TemporaryDirectory()
    >>> vtk = save_mesh(mesh, Path(folder.name) / "ball.vtk", point_data={"height": height})
    >>> stl = save_mesh(vtk, Path(folder.name) / "ball.stl")
    >>> vtk.name, stl.name
    ('ball.vtk', 'ball.stl')
    >>> load_mesh(stl)
    TriMesh(name='ball.stl', n_vertices=42, n_faces=80)
    >>> save_mesh(mesh, Path(folder.name) / "ball.obj", point_data={"height": height})
    Traceback (most recent call last):
    ...
    ValueError: ...ball.obj: .obj files hold no point data, so point_data ('height') would
    be lost; write .vtk, .vtp, .ply or leave point_data out
    >>> sorted(path.name for path in Path(folder.name).iterdir())
    ['ball.stl', 'ball.vtk']
    >>> folder.cleanup()
    """
    where = str(Path(os.fspath(path)))
    try:
        mesh = as_mesh(mesh)
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"{where}: cannot write this mesh: {exc}") from None
    return write_mesh(mesh, path, point_data=point_data, binary=binary,
                      coordinate_system=coordinate_system)


def _read_bytes(path: Path, where: str) -> bytes:
    _check_path(path, where)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"{where}: cannot read the file ({exc.strerror or exc})") from None
    except MemoryError:
        raise ValueError(f"{where}: the file is too large to read into memory") from None
    if not data.strip():
        raise ValueError(f"{where}: the file is empty")
    return data


def _out_of_memory(where: str, data: bytes, exc: BaseException) -> ValueError:
    return ValueError(
        f"{where}: reading the file ({len(data)} bytes) needs more memory than is "
        f"available ({type(exc).__name__}); its declared sizes may be corrupt"
    )


def _check_max_inflated_bytes(value) -> None:
    if value is not None and (isinstance(value, bool) or not isinstance(value, Integral)
                              or value < 0):
        raise ValueError(f"max_inflated_bytes must be a non-negative integer or None, "
                         f"got {value!r}")


def _check_path(path: Path, where: str) -> None:
    """A regular file, or the reason it is not (missing, a broken link, a link loop);
    ``where``: the path as the messages quote it."""
    try:
        mode = os.stat(path).st_mode
    except ValueError as exc:  # e.g. an embedded NUL byte
        shown = where.replace("\0", "\\0")
        raise ValueError(f"{shown}: not a usable path ({exc})") from None
    except FileNotFoundError:
        if os.path.islink(path):
            raise MeshFileNotFoundError(
                f"{where}: broken symbolic link to {os.readlink(path)}, which does not exist"
            ) from None
        raise MeshFileNotFoundError(f"{where}: no such file") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ValueError(f"{where}: symbolic link loop: the path never resolves to a "
                             "file") from None
        raise ValueError(f"{where}: cannot access the file ({exc.strerror or exc})") from None
    if not stat.S_ISREG(mode):
        raise ValueError(f"{where}: not a regular file")


def as_mesh(obj, *, name: str | None = None) -> TriMesh:
    """Coerce ``obj`` to a :class:`~sklearn_gsgw.mesh.TriMesh`.

    Parameters
    ----------
    obj : TriMesh, str, os.PathLike, (V, F) tuple or list, dict, or a mesh object
        - a :class:`TriMesh`: returned as is;
        - a path: read with :func:`load_mesh` (named after the file);
        - ``(V, F)``: vertices (m, 3) and triangles (n, 3);
        - a dict with ``"vertices"`` and ``"faces"`` (and optionally ``"name"``);
        - a ``trimesh.Trimesh``, ``pyvista.PolyData`` (triangulated if needed) or
          ``meshio.Mesh`` (its ``triangle``, ``quad`` and ``polygon`` cells). These libraries
          are never imported here; objects are recognized by their attributes.
    name : str, optional
        Name for error messages (e.g. ``"X[3]"``) when the object has none of its
        own; a path is always named after its file.

    Returns
    -------
    TriMesh
        Holding copies: the caller's arrays are never aliased or modified.

    Raises
    ------
    TypeError
        For objects that are not mesh-like, naming the item and its type.
    ValueError
        For mesh-like objects with bad content (see :class:`TriMesh`, :func:`load_mesh`).

    See Also
    --------
    load_mesh : What a path is read with.
    sklearn_gsgw.mesh.TriMesh : The result.

    Examples
    --------
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.io import as_mesh
    >>> ball = make_icosphere(1)
    >>> as_mesh((ball.vertices, ball.faces), name="X[0]")
    TriMesh(name='X[0]', n_vertices=42, n_faces=80)
    >>> as_mesh({"vertices": ball.vertices, "faces": ball.faces, "name": "left lunate"})
    TriMesh(name='left lunate', n_vertices=42, n_faces=80)
    >>> as_mesh(ball) is ball
    True
    >>> as_mesh(42, name="X[3]")
    Traceback (most recent call last):
    ...
    TypeError: X[3]: cannot interpret an object of type builtins.int as a mesh; pass a path,
    (vertices, faces), a dict, a TriMesh, or a trimesh/pyvista/meshio mesh
    """
    label = name or "mesh"
    if isinstance(obj, TriMesh):
        return obj
    if isinstance(obj, (str, os.PathLike)):
        return load_mesh(obj)
    if isinstance(obj, dict):
        missing = [key for key in ("vertices", "faces") if key not in obj]
        if missing:
            raise ValueError(f"{label}: mesh dict has no {' or '.join(map(repr, missing))} key")
        return TriMesh(obj["vertices"], obj["faces"], str(obj.get("name") or label))
    if isinstance(obj, (tuple, list)):
        if len(obj) != 2:
            raise ValueError(
                f"{label}: a mesh given as a {type(obj).__name__} must be (vertices, faces), "
                f"got {len(obj)} items"
            )
        return TriMesh(obj[0], obj[1], label)
    kind = _library_kind(obj)
    if kind == "meshio":
        return _from_meshio(obj, label)
    if kind == "pyvista":
        return _from_pyvista(obj, label)
    if kind == "trimesh":
        return TriMesh(np.asarray(obj.vertices), np.asarray(obj.faces), _own_name(obj, label))
    raise TypeError(
        f"{label}: cannot interpret an object of type {type(obj).__module__}."
        f"{type(obj).__qualname__} as a mesh; pass a path, (vertices, faces), a dict, "
        "a TriMesh, or a trimesh/pyvista/meshio mesh"
    )


def _library_kind(obj) -> str | None:
    """Recognize meshio, pyvista and trimesh meshes by module name, then by attributes."""
    module = type(obj).__module__.split(".")[0]
    if module in ("meshio", "pyvista", "trimesh"):
        return module
    if hasattr(obj, "cells_dict") and hasattr(obj, "points"):
        return "meshio"
    if hasattr(obj, "points") and hasattr(obj, "faces") and hasattr(obj, "n_points"):
        return "pyvista"
    if hasattr(obj, "vertices") and hasattr(obj, "faces"):
        return "trimesh"
    return None


def _own_name(obj, default: str) -> str:
    metadata = getattr(obj, "metadata", None)
    if isinstance(metadata, dict):
        for key in ("file_name", "name"):
            if metadata.get(key):
                return str(metadata[key])
    return default


def _from_meshio(mesh, name: str) -> TriMesh:
    """Triangle, quad and polygon blocks, fan-triangulated; other cells (points, lines,
    volumes) are not part of a surface. Higher-order surface cells are refused."""
    types = [block.type for block in mesh.cells]
    higher_order = sorted({t for t in types if t.startswith(("triangle", "quad"))
                           and t not in ("triangle", "quad")})
    if higher_order:
        raise ValueError(f"{name}: meshio mesh has higher-order cells {higher_order}; "
                         "only linear triangles, quads and polygons are read")
    polygons = [np.asarray(block.data) for block in mesh.cells
                if block.type in ("triangle", "quad") or block.type.startswith("polygon")]
    if not polygons:
        raise ValueError(
            f"{name}: meshio mesh has no triangle, quad or polygon cells "
            f"(has {sorted(set(types)) or 'none'})"
        )
    faces = [
        fan_triangulate(p.ravel(), np.arange(len(p) + 1) * p.shape[1], name) for p in polygons
    ]
    return TriMesh(np.asarray(mesh.points)[:, :3], np.concatenate(faces), name)


def _from_pyvista(mesh, name: str) -> TriMesh:
    if not getattr(mesh, "is_all_triangles", True):
        mesh = mesh.triangulate()
    flat = np.asarray(mesh.faces, dtype=np.int64)
    if flat.size % 4 or np.any(flat[::4] != 3):
        raise ValueError(f"{name}: pyvista mesh still has non-triangle faces after triangulate()")
    return TriMesh(np.asarray(mesh.points), flat.reshape(-1, 4)[:, 1:], name)
