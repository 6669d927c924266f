"""The maps section of the report: where the groups differ, for each mapped bone-side.

Per side a summary table (subjects, template, significant share of the surface, the
largest effect, the smallest corrected p) and the correspondence QC table (the worst mesh
of each check); per bone-side the effect figure (the mean bone from six views coloured
by the group difference in mm, the significant region outlined) and the shape-model
figure (modes 1 and 2 at the mean and +-2 SD); in ``report.html`` one interactive 3-D view
of all the maps (plotly, inlined once; without plotly the static figures stand and the
page says how to get it); and the methods paragraph of the maps. Nothing is computed here
but the drawing and the text: the maps come with the result
(:attr:`~sklearn_gsgw.study.StudyResult.maps`).
"""

from __future__ import annotations

import html

import numpy as np

from ..correspondence.qc import (
    MAX_AMBIGUITY,
    MAX_POSE_DEVIATION,
    MAX_RESIDUAL,
    MIN_COVERAGE,
    SCALE_RANGE,
)
from .map_figures import format_significant_share, plot_effect_maps, plot_shape_modes
from .map_files import map_stem
from .map_surface import area_share
from .map_view import PLOTLY_HINT, effect_views_html, plotly_available
from .maps import BoneSideMap, group_split
from .names import bone_label, side_label
from .report_style import html_figure
from .report_tables import SIGNIFICANT, Cell, Grid, format_pvalue, html_grid, markdown_grid
from .sides import POOLED

__all__ = ["make_map_figures", "map_captions", "maps_html", "maps_markdown", "maps_methods"]


def _where(m: BoneSideMap) -> str:
    return f"{bone_label(m.bone)} ({side_label(m.side).lower()})"


def _sizes(m: BoneSideMap) -> str:
    counts = {c: int(np.count_nonzero(m.groups == c)) for c in m.classes}
    return ", ".join(f"{c}: {n}" for c, n in counts.items())


def _contrasts(m: BoneSideMap) -> list:
    """(label, effect (m,)) of each contrast: second group minus first, or each pair."""
    if m.pairs is None:
        return [(f"{m.classes[1]} - {m.classes[0]}", m.effect)]
    return [(f"{b} - {a}", row) for (a, b), row in zip(m.pairs, m.effect, strict=True)]


def _test_text(m: BoneSideMap) -> str:
    how = (f"all {m.n_permutations:,} relabelings" if m.exact
           else f"{m.n_permutations:,} permutations")
    return (f"max-statistic permutation test ({how}), family-wise alpha = {m.alpha:g} over "
            f"the {m.n_vertices:,} vertices")


# --------------------------------------------------------------------------- figures


def _names(m: BoneSideMap) -> tuple[str, str]:
    stem = map_stem(m.side, m.bone)
    return f"map_{stem}", f"modes_{stem}"


def _share_text(m: BoneSideMap) -> str:
    return format_significant_share(area_share(m.vertices, m.faces, m.significant),
                                    int(m.significant.sum()))


def _shared_range_text(m: BoneSideMap) -> str:
    return ("" if m.pairs is None else
            " One colour range for all the pairs (the largest |effect| over them).")


def _effect_figure(m: BoneSideMap):
    return plot_effect_maps(m.vertices, m.faces, _contrasts(m), significant=m.significant,
                            label="normal displacement",
                            title=f"{_where(m)} (n = {m.n_subjects}; {_sizes(m)})")


def make_map_figures(result) -> dict:
    """``{name: Figure}``: per mapped bone-side ``map_<side>_<bone>`` (the effect) and
    ``modes_<side>_<bone>`` (the shape model's first two modes)."""
    figures = {}
    for m in (result.maps or {}).values():
        effect_name, modes_name = _names(m)
        figures[effect_name] = _effect_figure(m)
        figures[modes_name] = plot_shape_modes(
            m.shape_model, m.faces, modes=(0, 1), sd=2.0,
            title=f"{_where(m)}: shape model (n = {m.n_subjects})")
    return figures


def map_captions(result) -> dict:
    """The caption of each figure of :func:`make_map_figures`, saying what is shown."""
    captions = {}
    for m in (result.maps or {}).values():
        effect_name, modes_name = _names(m)
        covariates = (f", adjusted for {', '.join(m.covariates)}" if m.covariates else "")
        captions[effect_name] = (
            f"Where the groups differ, {_where(m).lower()}: the Procrustes mean bone "
            f"(template: {m.template}) seen along each principal axis from both ends, "
            f"coloured by the difference of the group means of the normal displacement "
            f"({'; '.join(label for label, _ in _contrasts(m))}{covariates}; mm; red: "
            f"the second group's surface lies further out). The black line outlines the "
            f"vertices whose corrected p is below {m.alpha:g} ({_test_text(m)}): "
            f"{_share_text(m)} of the surface.{_shared_range_text(m)} n = {m.n_subjects} "
            f"({_sizes(m)}).")
        ratios = ", ".join(f"mode {k + 1} {100 * r:.0f} %"
                           for k, r in enumerate(m.mode_variance_ratio[:2]))
        captions[modes_name] = (
            f"Shape model of the {_where(m).lower()} (generalized Procrustes analysis with "
            f"scaling, PCA of the Procrustes coordinates; n = {m.n_subjects}): modes 1 "
            f"and 2 at the mean and +-2 SD, coloured by the normal displacement from the "
            f"mean (mm); share of the shape variance: {ratios}.")
    return captions


# --------------------------------------------------------------------------- tables


def _summary_grid(maps: list, side: str) -> Grid:
    rows, index = [], []
    for m in maps:
        contrasts = _contrasts(m)
        label, effect = max(contrasts, key=lambda c: np.abs(c[1]).max())
        peak = int(np.argmax(np.abs(effect)))
        index.append(bone_label(m.bone))
        left_out = f"; {len(m.left_out)} left out (size)" if len(m.left_out) else ""
        rows.append([Cell(f"{m.n_subjects} ({_sizes(m)}){left_out}"),
                     Cell(f"{m.n_vertices:,}"),
                     Cell(_share_text(m)),
                     Cell(f"{effect[peak]:+.3g} ({label})"),
                     Cell(format_pvalue(float(m.pvalue_corrected.min())),
                          significant=bool(m.significant.any()))])
    columns = [("", "subjects"), ("", "template vertices"), ("", "significant area"),
               ("", "largest effect (mm)"), ("", "smallest corrected p")]
    return Grid("Bone", index, columns, rows,
                caption=f"{side_label(side)}: vertex-wise maps (normal displacement, "
                        "max-statistic family-wise correction over the vertices)",
                legend=["significant area: the share of the mean bone's surface whose "
                        "corrected p is below alpha (the outlined region of the figures); "
                        f"{SIGNIFICANT}: some vertex has a corrected p below alpha"])


def _worst(table, column, largest: bool) -> Cell:
    row = table.loc[table[column].idxmax() if largest else table[column].idxmin()]
    return Cell(f"{row[column]:.3g} ({row['mesh']})")


def _qc_grid(maps: list, side: str) -> Grid:
    rows, index = [], []
    for m in maps:
        qc, failed = m.qc, m.qc_failed()
        flipped = qc.loc[failed["orientation"], "mesh"].tolist()
        turned = qc.loc[failed["pose"], "mesh"].tolist()
        sized = qc.loc[failed["scale"], "mesh"].tolist() + [
            f"{row.mesh} (left out: {row.relative_size:.3g}x)"
            for row in m.left_out.itertuples(index=False)]
        split = group_split(m)
        index.append(bone_label(m.bone))
        rows.append([_worst(qc, "residual", True),
                     _worst(qc, "ambiguity", True),
                     Cell(f"{int(failed['ambiguity'].sum())} of {len(qc)}"),
                     Cell(", ".join(flipped) if flipped else "none"),
                     Cell(", ".join(turned) if turned else "none"),
                     Cell(", ".join(sized) if sized else "none"),
                     _worst(qc, "coverage", False),
                     Cell(f"{int(failed.any(axis=1).sum())} of {len(qc)}"
                          + (f" (mostly one group: {split})" if split else ""))])
    columns = [("residual", "worst (mesh)"), ("ambiguity", "worst (mesh)"),
               ("ambiguity", f"> {MAX_AMBIGUITY:g}"), ("orientation", "mirrored?"),
               ("pose", f"turned > {MAX_POSE_DEVIATION:g} deg"),
               ("size", "outside " + "-".join(f"{v:g}" for v in SCALE_RANGE)),
               ("coverage", "worst (mesh)"), ("", "meshes failing a check")]
    legend = [f"residual: RMS distance of the corresponding points from the moved template "
              f"over sqrt(area), limit {MAX_RESIDUAL:g}; ambiguity: residual of the pose "
              f"over that of the best other pose (half turns), limit {MAX_AMBIGUITY:g} "
              f"(near-symmetric bones come close to 1: the common frame decides); "
              f"mirrored?: meshes whose mirror image fits clearly better (a left bone "
              f"given as a right one); pose: meshes turned by more than "
              f"{MAX_POSE_DEVIATION:g} degrees from the pose most meshes share (a "
              f"half-turned map, or another scanner frame); size: meshes whose scale is "
              f"outside {SCALE_RANGE[0]:g}-{SCALE_RANGE[1]:g} times the median (other units "
              f"or another bone); a mesh whose length sqrt(area / median area) is outside "
              f"that range is left out of the map before the correspondence (see the "
              f"notes); coverage: share of the template reached by the "
              f"inverse map, limit {MIN_COVERAGE:g}. Every mesh: maps/<side>_<bone>_qc.csv"]
    return Grid("Bone", index, columns, rows,
                caption=f"{side_label(side)}: correspondence quality checks", legend=legend)


def _by_side(result) -> dict:
    sides = {}
    for m in (result.maps or {}).values():
        sides.setdefault(m.side, []).append(m)
    return sides


# --------------------------------------------------------------------------- text


def maps_methods(result) -> str:
    """The methods paragraph of the maps (empty without maps)."""
    maps = list((result.maps or {}).values())
    if not maps:
        return ""
    m = maps[0]
    covariates = (f"{' + '.join(m.covariates)} + group" if m.covariates else "group")
    scheme = "Freedman-Lane residual permutation" if m.covariates else "label permutation"
    where = ", ".join(_where(x) for x in maps)
    choice = result.parameters.get("maps", {}).get("choice", "given")
    choice = choice if isinstance(choice, str) else ", ".join(choice)
    sides = ("each side on its own" if result.parameters.get("sides") != POOLED else
             "sides pooled: the left bones mirrored onto the right ones")
    left_out = sum(len(x.left_out) for x in maps)
    sizes = (f"; {left_out} mesh{'es' if left_out != 1 else ''} left out, whose length "
             f"sqrt(area / median area) was outside {SCALE_RANGE[0]:g}-{SCALE_RANGE[1]:g} "
             f"times the bone-side's median: another unit" if left_out else "")
    return (
        f"Vertex-wise maps ({len(maps)} bone-side{'s' if len(maps) != 1 else ''}: {where}; "
        f"chosen: {choice}). Each bone "
        f"side's meshes ({sides}{sizes}) were put in dense correspondence with a "
        f"template (BoneCorrespondence): the medoid mesh, remeshed to at most 5,000 "
        f"vertices, refined once into the cohort's mean shape by generalized Procrustes "
        f"analysis of the maps onto it that share the cohort's pose; each map a "
        f"similarity (rotation, translation, scale) from the common frame (or from the "
        f"principal axes where they fit clearly better), screened from 11 starting "
        f"rotations and refined "
        f"by point-to-plane ICP, then each template vertex projected onto the subject's "
        f"surface. The corresponding points were superimposed by generalized Procrustes "
        f"analysis with scaling (put back at their mean centroid size, in mesh units), and "
        f"at every template vertex each subject's signed displacement from the Procrustes "
        f"mean along its outward normal was modelled as displacement ~ {covariates} "
        f"(t statistic for two groups, F for more), tested by {scheme} with "
        f"{result.parameters.get('n_permutations')} permutations (the bone-side's seed of "
        f"the group tests), the family-wise error over the vertices controlled by the "
        f"maximum statistic (Westfall-Young); significant: corrected p < {m.alpha:g}. The "
        f"effect is the covariate-adjusted difference of the group means of the normal "
        f"displacement. Shape model: PCA of the Procrustes coordinates, modes shown at "
        f"+-2 SD. Files: maps/<side>_<bone>.vtp and .vtk (mean bone with the arrays), .csv "
        f"(one row per vertex), _qc.csv (correspondence checks per mesh).")


def _view_html(result) -> str:
    views = []
    for m in result.maps.values():
        label, effect = _contrasts(m)[0]
        views.append({"label": _where(m), "vertices": m.vertices, "faces": m.faces,
                      "effect": effect, "significant": m.significant,
                      "quantity": f"normal displacement {label}",
                      "title": f"{_where(m)}: {label}, outlined: corrected p < {m.alpha:g}"})
    view = effect_views_html(views, include_plotlyjs=True, div_id="maps-3d")
    if view is None:
        return (f'<p class="notes">The interactive 3-D view of the maps needs plotly '
                f"({html.escape(PLOTLY_HINT)}); the figures above show the same maps.</p>")
    return f'<div class="map-view">{view}</div>'


def maps_markdown(result, figure_files: dict) -> list[str]:
    """The lines of the maps section of ``report.md`` (none without maps)."""
    if not result.maps:
        return []
    captions = map_captions(result)
    parts = ["## Where the groups differ: vertex-wise maps", ""]
    for side, maps in _by_side(result).items():
        parts += [markdown_grid(_summary_grid(maps, side)), "",
                  markdown_grid(_qc_grid(maps, side)), ""]
    for name, path in figure_files.items():
        if name in captions:
            parts += [f"![{captions[name]}]({path})", "", captions[name], ""]
    parts += ["The interactive 3-D view of the maps is in report.html"
              f"{'' if plotly_available() else f' (it needs plotly: {PLOTLY_HINT})'}; the "
              "surfaces "
              "with their arrays are in maps/ (.vtp, .vtk: 3D Slicer, ParaView).", ""]
    return parts


def maps_html(result, images: dict) -> list[str]:
    """The HTML fragments of the maps section of ``report.html`` (none without maps)."""
    if not result.maps:
        return []
    captions = map_captions(result)
    parts = ["<h2>Where the groups differ: vertex-wise maps</h2>"]
    for side, maps in _by_side(result).items():
        parts += [html_grid(_summary_grid(maps, side)), html_grid(_qc_grid(maps, side))]
    parts.append(_view_html(result))
    parts += [html_figure(name, image, captions[name]) for name, image in images.items()
              if name in captions]
    return parts
