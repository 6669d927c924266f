"""The files of the study's maps: one surface with its arrays, one table, one QC table.

Per mapped bone-side ``maps/<side>_<bone>``:

- ``.vtp`` (VTK XML PolyData) and ``.vtk`` (legacy VTK): the mean bone with the point
  data of :func:`point_data`, for 3D Slicer and ParaView, declaring the coordinate system
  of the input files (``BoneSideMap.coordinate_system``: 3D Slicer's ``SPACE=`` tag;
  none when the inputs declare none);
- ``.csv``: one row per template vertex (its position, the effect, the statistic, the
  p-values, the significance and the modes' normal displacements);
- ``_qc.csv``: one row per mesh of the bone-side's group tests (:func:`qc_table`): the
  correspondence checks and the size of each mapped mesh, and the meshes left out of the
  map for their size (``status`` ``"left out"``, with the reason and the fix).
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from ..io import save_mesh
from ..mesh import TriMesh
from .maps import BoneSideMap

__all__ = ["map_stem", "point_data", "qc_table", "vertex_table", "write_map_files"]

SIDE_WORDS = {"R": "right", "L": "left"}


def _safe(text) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", str(text))


def map_stem(side, bone) -> str:
    """``"right_cap"``: the name of one bone-side's map files (file-name safe)."""
    return f"{SIDE_WORDS.get(side) or 'side_' + _safe(side)}_{_safe(bone)}"


def _effects(m: BoneSideMap) -> dict:
    """``effect_mm`` (two groups), or ``effect_mm_<b>_minus_<a>`` per pair."""
    if m.pairs is None:
        return {"effect_mm": m.effect}
    return {f"effect_mm_{_safe(b)}_minus_{_safe(a)}": row
            for (a, b), row in zip(m.pairs, m.effect, strict=True)}


def point_data(m: BoneSideMap) -> dict:
    """The per-vertex arrays of the map files.

    ``effect_mm`` (the group difference of the normal displacement, second group minus
    first, mesh units; ``effect_mm_<b>_minus_<a>`` per pair of groups for more), ``t`` (or
    ``F``), ``p`` (per vertex, uncorrected), ``p_corrected`` (family-wise, max statistic),
    ``significant`` (1 where ``p_corrected < alpha``, else 0), ``normal`` (outward unit
    normals, 3 components), and per mode k of the shape model ``mode_k`` (the displacement
    of one standard deviation along the mode, 3 components: ParaView's Warp By Vector
    with scale factor +-2 shows mean +- 2 SD) and ``mode_k_normal`` (its normal
    component, for colouring).
    """
    data = {**_effects(m), m.statistic_name: m.statistic, "p": m.pvalue,
            "p_corrected": m.pvalue_corrected,
            "significant": m.significant.astype(np.float64), "normal": m.normals}
    for k in range(len(m.modes)):
        data[f"mode_{k + 1}"] = m.modes[k]
        data[f"mode_{k + 1}_normal"] = m.mode_normal[k]
    return data


def vertex_table(m: BoneSideMap) -> pd.DataFrame:
    """One row per template vertex: ``vertex``, ``x``, ``y``, ``z``, the effect(s), the
    statistic, ``p``, ``p_corrected``, ``significant`` and ``mode_k_normal``."""
    columns = {"vertex": np.arange(m.n_vertices), "x": m.vertices[:, 0],
               "y": m.vertices[:, 1], "z": m.vertices[:, 2], **_effects(m),
               m.statistic_name: m.statistic, "p": m.pvalue,
               "p_corrected": m.pvalue_corrected, "significant": m.significant}
    for k in range(len(m.modes)):
        columns[f"mode_{k + 1}_normal"] = m.mode_normal[k]
    return pd.DataFrame(columns)


def qc_table(m: BoneSideMap) -> pd.DataFrame:
    """``_qc.csv``: ``m.qc`` (the correspondence checks and ``relative_size`` of each
    mapped mesh) with ``status`` ``"mapped"``, then one row per mesh of ``m.left_out``
    (``subject``, ``mesh``, ``relative_size``; the checks empty) with ``status``
    ``"left out"``; ``reason`` says why a mesh was left out and how to rescale it
    (``""`` for a mapped one)."""
    mapped = m.qc.assign(status="mapped", reason="")
    if m.left_out.empty:
        return mapped
    rest = m.left_out.assign(status="left out").reindex(columns=mapped.columns)
    return pd.concat([mapped, rest], ignore_index=True)


def write_map_files(maps: dict, out, save) -> dict:
    """Write every bone-side's map files into ``out / "maps"``.

    ``save(name, text=...)`` writes a text file of the report (atomically); the surfaces
    go through :func:`~sklearn_gsgw.io.save_mesh` (atomic too). Returns the surfaces
    written, by their name in the report folder (``"maps/right_cap.vtp"``) to their path.
    """
    written = {}
    (out / "maps").mkdir(parents=True, exist_ok=True)
    for (side, bone), m in maps.items():
        stem = f"maps/{map_stem(side, bone)}"
        surface = TriMesh(m.vertices, m.faces, f"{bone} {side} mean")
        arrays = point_data(m)
        for suffix in (".vtp", ".vtk"):
            written[stem + suffix] = save_mesh(surface, out / (stem + suffix),
                                               point_data=arrays,
                                               coordinate_system=m.coordinate_system)
        save(f"{stem}.csv", text=vertex_table(m).to_csv(index=False))
        save(f"{stem}_qc.csv", text=qc_table(m).to_csv(index=False))
    return written
