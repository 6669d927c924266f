"""The study's maps: where on each bone the groups differ.

For every mapped bone-side (``run_study(maps=...)``), on the meshes of the subjects its
group tests used, as the study solved them (each side on its own; with pooled sides the
left bones mirrored onto the right ones), less those of another size:

0. a mesh whose length ``sqrt(area / median area)`` against the bone-side's meshes is
   outside :data:`~sklearn_gsgw.correspondence.qc.SCALE_RANGE` (the correspondence's
   ``scale`` check, :func:`~sklearn_gsgw.correspondence.qc.size_outliers`: another unit,
   such as metres among millimetres, or another bone) is left out of the map (the
   template, the mean, the shape model and the vertex-wise test), named in a note with its
   size and the rescaling that undoes it, and listed in ``BoneSideMap.left_out``; when
   that leaves a group with fewer than two subjects (or no residual degree of freedom),
   the bone-side is not mapped, with a note. The group tests keep every mesh;
1. dense correspondence (:class:`~sklearn_gsgw.correspondence.BoneCorrespondence`, the
   mean template);
2. the statistical shape model (:class:`~sklearn_gsgw.shape_model.ShapeModel`: GPA with
   scaling, PCA of the Procrustes coordinates);
3. the vertex-wise test (:class:`~sklearn_gsgw.stats.VertexwiseGroupTest`: the signed
   normal displacement from the Procrustes mean, a per-vertex t (F for more groups), the
   max-statistic permutation correction over the vertices; with the study's covariates by
   Freedman-Lane), with ``n_permutations`` and the bone-side's seed of the group tests
   (:func:`~.group_tests.bone_side_seed`).

The map is drawn on the Procrustes mean bone put back in the template's frame (the
scanner frame of the subject the template was chosen from), in mesh units: with every
mapped mesh in one unit, it overlays that subject's scan. The bone-sides
run in parallel (``n_jobs``), each in one worker. The figures and files are
:mod:`.report_maps`'s.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .._parallel import parallel_map
from ..correspondence import BoneCorrespondence
from ..correspondence.qc import SCALE_RANGE, qc_failures, relative_sizes, size_outliers
from ..mesh import repair_mesh
from ..procrustes import similarity_procrustes
from ..shape_model import ShapeModel
from ..stats import VertexwiseGroupTest
from .cohort_checks import unit_factor, unit_fix
from .coordinate_systems import map_coordinate_system
from .group_tests import ALPHA, bone_side_seed, testability
from .names import bone_sides_as_written, ordered_bones, ordered_sides
from .spectra import task_mesh

__all__ = ["MAP_CHOICES", "N_MODES", "BoneSideMap", "check_map_choice", "check_maps",
           "maps_record", "run_maps"]

#: ``run_study(maps=...)`` by name: every testable bone-side, or those whose group test
#: of the first descriptor rejects after the Holm correction over the side's bones.
MAP_CHOICES = ("all", "significant")
#: Modes of the shape model written to the map files.
N_MODES = 3
#: The correction of the vertex-wise test.
CORRECTION = "max"
#: Columns of ``BoneSideMap.left_out``.
LEFT_OUT_COLUMNS = ("subject", "mesh", "relative_size", "reason")


def _no_left_out() -> pd.DataFrame:
    return pd.DataFrame(columns=list(LEFT_OUT_COLUMNS))


@dataclass(frozen=True, eq=False)
class BoneSideMap:
    """The map of one bone-side: the mean bone, the group effect, the test, the modes, QC.

    Attributes
    ----------
    side, bone : str
    subjects : ndarray of shape (n,)
        The subjects mapped, in the order of the group tests.
    groups : ndarray of shape (n,)
        Their group labels; ``classes`` the sorted labels.
    vertices : ndarray of shape (m, 3)
        The Procrustes mean bone (``VertexwiseGroupTest.mean_shape_``, mesh units), moved
        rigidly into the frame of ``template``.
    faces : ndarray of shape (f, 3)
        The template's triangles.
    effect : ndarray of shape (m,) or (n_pairs, m)
        The covariate-adjusted group difference of the normal displacement in mesh units
        (second class minus first; for more groups one row per pair of ``pairs``).
    statistic : ndarray of shape (m,)
        t (two groups, positive where the second group lies further out) or F.
    pvalue, pvalue_corrected : ndarray of shape (m,)
        Per-vertex permutation p, and the family-wise corrected one (max statistic).
    significant : ndarray of bool, shape (m,)
        ``pvalue_corrected < alpha``.
    normals : ndarray of shape (m, 3)
        Outward unit normals of ``vertices``.
    modes : ndarray of shape (k, m, 3)
        The first k modes of the shape model as displacements of one standard deviation
        (mesh units, in the frame of ``vertices``); ``mode_normal`` (k, m) their normal
        components and ``mode_variance_ratio`` (k,) their shares of the shape variance.
    shape_model : ShapeModel
        The fitted model (its modes in its own Procrustes frame).
    qc : DataFrame
        ``BoneCorrespondence.qc_`` with the ``subject`` of each mesh in front and its
        ``relative_size`` (``sqrt(area / median area)`` over the bone-side's meshes of
        the group tests, those left out included) at the end; one row per mapped mesh.
    template : str
        How the template was made, e.g. ``"mean shape of 20 (medoid: subject 90004),
        1,502 vertices"``.
    pairs, classes, n_permutations, exact, alpha, correction, statistic_name, covariates
        As in :class:`~sklearn_gsgw.stats.VertexwiseGroupTest` (``statistic_name`` is
        ``"t"`` or ``"F"``), and the covariates of the model.
    coordinate_system : {"LPS", "RAS"} or None
        The anatomical coordinate system the files of the meshes declare (3D Slicer's
        ``SPACE=`` tag, :func:`~.coordinate_systems.map_coordinate_system`), which the map
        files declare; None when none declares one.
    left_out : DataFrame
        The meshes of the group tests left out of the map for their size (columns
        ``subject``, ``mesh``, ``relative_size``, ``reason``; empty when none was).
    """

    side: str
    bone: str
    subjects: np.ndarray
    groups: np.ndarray
    classes: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    effect: np.ndarray
    statistic: np.ndarray
    pvalue: np.ndarray
    pvalue_corrected: np.ndarray
    significant: np.ndarray
    normals: np.ndarray
    modes: np.ndarray
    mode_normal: np.ndarray
    mode_variance_ratio: np.ndarray
    shape_model: ShapeModel
    qc: pd.DataFrame
    template: str
    pairs: list | None
    n_permutations: int
    exact: bool
    alpha: float
    correction: str
    statistic_name: str
    covariates: tuple
    coordinate_system: str | None = None
    left_out: pd.DataFrame = dataclasses.field(default_factory=_no_left_out)

    @property
    def n_subjects(self) -> int:
        return len(self.subjects)

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    def qc_failed(self) -> pd.DataFrame:
        """:func:`~sklearn_gsgw.correspondence.qc.qc_failures` of :attr:`qc`."""
        return qc_failures(self.qc)


# --------------------------------------------------------------------------- choice


def _pairs_text(text: str) -> tuple[tuple[str, str], ...]:
    """``"cap:R,lun:L"`` -> ``(("R", "cap"), ("L", "lun"))``."""
    pairs = []
    for item in (part.strip() for part in text.split(",")):
        bone, _, side = item.rpartition(":")
        if not bone.strip() or not side.strip():
            raise ValueError(f"maps={text!r}: expected 'all', 'significant' or BONE:SIDE "
                             f"pairs such as 'cap:R,lun:L'; {item!r} is not one")
        pairs.append((side.strip(), bone.strip()))
    return tuple(dict.fromkeys(pairs))


def check_maps(maps) -> str | tuple[tuple[str, str], ...] | None:
    """``run_study(maps=...)`` normalized: None (no maps), ``"all"``, ``"significant"``
    or a tuple of (side, bone) pairs (from a sequence of pairs or a ``"cap:R,lun:L"``
    string); a ValueError saying what is accepted otherwise."""
    if maps is None or maps is False:
        return None
    if maps is True:
        return "significant"
    if isinstance(maps, str):
        return maps if maps in MAP_CHOICES else _pairs_text(maps)
    try:
        pairs = [tuple(pair) for pair in maps]
    except TypeError:
        pairs = None
    if not pairs or any(len(pair) != 2 for pair in pairs):
        raise ValueError(f"maps must be None, 'all', 'significant', a 'BONE:SIDE,...' string "
                         f"or a sequence of (side, bone) pairs; got {maps!r}")
    return tuple(dict.fromkeys((str(side), str(bone)) for side, bone in pairs))


def check_map_choice(table: pd.DataFrame, maps) -> None:
    """A ValueError naming the requested bone-sides that the table does not hold."""
    if not isinstance(maps, tuple):
        return
    present = set(zip(table["side"].astype(str), table["bone"].astype(str), strict=True))
    written = bone_sides_as_written(maps, sorted(present))
    missing = [f"{bone}:{side}" for side, bone in written if (side, bone) not in present]
    if missing:
        have = ", ".join(f"{b}:{s}" for s, b in sorted(present))
        raise ValueError(f"maps: bone-side(s) {', '.join(missing)} not in the table (BONE:SIDE "
                         f"of the meshes: {have})")


def _chosen(tested, settings, notes: list) -> list:
    """The planned tests (one per bone-side, of the first descriptor) to map."""
    first = settings.descriptors[0]
    plans = {(p.side, p.bone): p for p in tested.plan if p.descriptor == first}
    if isinstance(settings.maps, tuple):
        wanted = list(bone_sides_as_written(settings.maps, plans))
    else:
        results = tested.results[tested.results["descriptor"] == first]
        if settings.maps == "significant":
            results = results[results["permutation_p_holm"] < ALPHA]
        wanted = [(side, bone) for side in ordered_sides(results["side"])
                  for bone in ordered_bones(results.loc[results["side"] == side, "bone"])]
    chosen = []
    for key in wanted:
        plan = plans.get(key)
        if plan is None or not plan.testable:
            notes.append(f"maps: {key[1]}:{key[0]} not mapped: "
                         f"{plan.note if plan is not None else 'no group test'}")
        else:
            chosen.append(plan)
    if settings.maps == "significant" and not chosen:
        notes.append(f"maps: no bone-side's {first} group test rejects at {ALPHA} after the "
                     f"Holm correction, so none was mapped (maps='all' maps every testable one)")
    return chosen


# --------------------------------------------------------------------------- one bone-side


def _template_text(model: BoneCorrespondence, subjects) -> str:
    index = model.template_index_
    medoid = f" (medoid: subject {subjects[index]})" if index is not None else ""
    return (f"mean shape of {len(subjects)}{medoid}, {model.n_vertices_:,} vertices"
            if model.template == "mean" else f"{model.template_.name}{medoid}, "
            f"{model.n_vertices_:,} vertices")


def _modes(model: ShapeModel, frame_rotation: np.ndarray, normals: np.ndarray):
    """The first N_MODES modes as 1-SD displacements (k, m, 3) in the map's frame, their
    normal components (k, m) and variance shares (k,)."""
    k = min(N_MODES, model.n_components_)
    unit = model.mean_centroid_size_ if model.scaling else 1.0
    vectors = (unit * np.sqrt(model.explained_variance_[:k, None])
               * model.components_[:k]).reshape(k, -1, 3) @ frame_rotation.T
    return (vectors, np.einsum("kmc,mc->km", vectors, normals),
            model.explained_variance_ratio_[:k].copy())


def map_bone_side(task) -> BoneSideMap:
    """The :class:`BoneSideMap` of one bone-side (runs in a worker).

    ``task`` is ``(side, bone, mesh_tasks, subjects, y, covariates, seed, options)``:
    ``mesh_tasks`` the :class:`~.spectra.MeshTask` of the subjects' meshes, ``options``
    holds ``n_permutations``, ``alpha``, ``covariates`` and ``on_invalid``.
    """
    side, bone, mesh_tasks, subjects, y, covariates, seed, options = task
    correspondence = BoneCorrespondence(qc_warning=False)
    Y = correspondence.fit_transform(_read_meshes(mesh_tasks, options["on_invalid"]))
    template = correspondence.template_
    test = VertexwiseGroupTest(n_permutations=options["n_permutations"],
                               alpha=options["alpha"], correction=CORRECTION,
                               random_state=seed, alpha_warning=False)  # the notes say it
    test.fit(Y, y, template=template, covariates=covariates)
    model = ShapeModel().fit(Y)
    # the Procrustes mean moved rigidly (no scaling: mesh units) onto the template
    place = similarity_procrustes(test.mean_shape_, np.asarray(template.vertices),
                                  scaling=False)
    normals = test.normals_ @ place.rotation.T
    qc_table = correspondence.qc_.copy()
    qc_table.insert(0, "subject", np.asarray(subjects))
    # the shape model's Procrustes frame is the test's (the same GPA of the same points)
    modes, normal_modes, ratios = _modes(model, place.rotation, normals)
    return BoneSideMap(
        side=side, bone=bone, subjects=np.asarray(subjects), groups=np.asarray(y),
        classes=test.classes_, vertices=place.apply(test.mean_shape_),
        faces=np.asarray(template.faces), effect=test.effect_, statistic=test.statistic_,
        pvalue=test.pvalue_, pvalue_corrected=test.pvalue_corrected_,
        significant=test.significant_, normals=normals, modes=modes,
        mode_normal=normal_modes, mode_variance_ratio=ratios, shape_model=model,
        qc=qc_table, template=_template_text(correspondence, list(subjects)),
        pairs=test.pairs_, n_permutations=test.n_permutations_, exact=test.exact_,
        alpha=float(options["alpha"]), correction=CORRECTION,
        statistic_name="t" if len(test.classes_) == 2 else "F",
        covariates=tuple(options["covariates"]),
        coordinate_system=map_coordinate_system([t.item for t in mesh_tasks]))


# --------------------------------------------------------------------------- the stage


def _read_meshes(tasks, on_invalid) -> list:
    """The meshes of the tasks as the study solved them: read, mirrored where the sides
    are pooled, and repaired with ``on_invalid="repair"`` (in the worker)."""
    meshes = []
    for task in tasks:
        mesh = task_mesh(task)[0]
        meshes.append(repair_mesh(mesh)[0] if on_invalid == "repair" else mesh)
    return meshes


def _size_reason(size: float) -> str:
    """Why a mesh ``size`` times the median length is left out, and how to undo it."""
    how, factor = ("smaller", 1.0 / size) if size < 1 else ("larger", size)
    low, high = SCALE_RANGE
    return (f"{size:.3g} times the median length of the bone-side's meshes (outside "
            f"{low:g}-{high:g}; another unit or another bone?): if in another unit, "
            f"{unit_fix(unit_factor(factor), how, 1)}, or re-export it in the unit of "
            f"the others (e.g. mm)")


def _size_check(plan, solved) -> tuple[np.ndarray, np.ndarray, pd.DataFrame]:
    """The relative sizes (n,) of a plan's meshes (from the areas of their spectra), which
    are kept (bool, n), and the table of those left out (:data:`LEFT_OUT_COLUMNS`)."""
    areas = [solved.spectra[i].total_area for i in plan.rows]
    sizes, out = relative_sizes(areas), size_outliers(areas)
    rows = np.asarray(plan.rows)[out]
    left_out = pd.DataFrame({"subject": solved.meta["subject"].to_numpy()[rows],
                             "mesh": [solved.mesh_names[i] for i in rows],
                             "relative_size": sizes[out],
                             "reason": [_size_reason(x) for x in sizes[out]]},
                            columns=list(LEFT_OUT_COLUMNS))
    return sizes, ~out, left_out


def _left_out_note(plan, left_out: pd.DataFrame, n: int, why: str) -> str:
    """The note on the meshes of a bone-side left out for their size."""
    where, k = f"{plan.bone}:{plan.side}", len(left_out)
    meshes = "; ".join(f"{row.mesh} (subject {row.subject}): {row.reason}"
                       for row in left_out.itertuples(index=False))
    if why:
        return (f"maps: {where} not mapped: {k} of its {n} meshes {'is' if k == 1 else 'are'}"
                f" of another size and left out ({meshes}); without "
                f"{'it' if k == 1 else 'them'}: {why}; the group tests keep every mesh")
    return (f"maps: {where}: {k} of {n} meshes left out of the map (template, mean, shape "
            f"model and vertex-wise test) for {'its' if k == 1 else 'their'} size, so that "
            f"the map is in one unit: {meshes}. The map is made of the other {n - k}; the "
            f"group tests keep every mesh (maps/*_qc.csv lists {'it' if k == 1 else 'them'}"
            f" as left out)")


def _with_sizes(m: BoneSideMap, sizes: np.ndarray, left_out: pd.DataFrame) -> BoneSideMap:
    qc = m.qc.copy()
    qc["relative_size"] = sizes
    return dataclasses.replace(m, qc=qc, left_out=left_out)


def run_maps(solved, tested, settings, notes: list) -> dict:
    """The maps of the bone-sides ``settings.maps`` names, ``{(side, bone): BoneSideMap}``
    in the order of the tables; the meshes left out for their size, the bone-sides not
    mapped and the correspondence checks that failed go to ``notes``."""
    meta = solved.meta
    options = {"n_permutations": settings.n_permutations, "alpha": ALPHA,
               "covariates": settings.covariates, "on_invalid": settings.on_invalid}
    tasks, checks = [], []
    for plan in _chosen(tested, settings, notes):
        sizes, kept, left_out = _size_check(plan, solved)
        rows = np.asarray(plan.rows)[kept]
        covariates = (meta.iloc[rows][list(settings.covariates)].reset_index(drop=True)
                      if settings.covariates else None)
        why = "" if kept.all() else testability(meta, rows, plan.y[kept],
                                                settings.covariates)[1].removeprefix(
                                                    "not tested: ")
        if len(left_out):
            notes.append(_left_out_note(plan, left_out, len(kept), why))
        if why:
            continue
        tasks.append((plan.side, plan.bone, [solved.tasks[i] for i in rows],
                      meta["subject"].to_numpy()[rows], np.asarray(plan.y)[kept], covariates,
                      bone_side_seed(settings.entropy, plan.side, plan.bone), options))
        checks.append((sizes[kept], left_out))
    done = parallel_map(map_bone_side, tasks, n_jobs=settings.n_jobs,
                        verbose=settings.verbose, desc="maps", unit="bone-side")
    maps = {(m.side, m.bone): _with_sizes(m, *check)
            for m, check in zip(done, checks, strict=True)}
    notes.extend(qc_notes(maps.values()))
    return maps


#: Failed correspondence checks whose rates differ by at least this between two groups
#: (and fail at least ``MIN_GROUP_SPLIT`` meshes) make the study warn that the map may
#: show the correspondence's differences rather than the bones'.
GROUP_SPLIT_RATE = 0.5
MIN_GROUP_SPLIT = 2


def qc_notes(maps: Sequence[BoneSideMap]) -> list[str]:
    """One note for the mapped bone-sides whose correspondences failed a check, and one
    per bone-side whose failures fall mostly in one group (:func:`group_split`)."""
    failing, split = [], []
    for m in maps:
        counts = m.qc_failed().sum()
        shown = ", ".join(f"{int(n)} {check}" for check, n in counts.items() if n)
        if shown:
            failing.append(f"{m.bone}:{m.side} ({shown} of {m.n_subjects})")
        text = group_split(m)
        if text:
            split.append(f"maps: {m.bone}:{m.side}: the failed correspondence checks fall "
                         f"mostly in one group ({text}): the map may show how the bones "
                         f"were mapped rather than how they differ (poses turned or "
                         f"ambiguous in one group only); see maps/*_qc.csv")
    if not failing:
        return split
    return ["maps: correspondence checks failed (see the correspondence QC table and "
            f"maps/*_qc.csv): {'; '.join(failing)}", *split]


def group_split(m: BoneSideMap) -> str:
    """``"M 5 of 5, F 0 of 5 fail: pose"`` when the share of meshes failing a check
    differs by at least ``GROUP_SPLIT_RATE`` between two groups and at least
    ``MIN_GROUP_SPLIT`` fail, else ``""``; the checks that fail are named."""
    checks = m.qc_failed()
    failed = checks.any(axis=1).to_numpy()
    groups = np.asarray(m.groups)
    if failed.sum() < MIN_GROUP_SPLIT:
        return ""
    rates = {g: failed[groups == g].mean() for g in m.classes}
    if max(rates.values()) - min(rates.values()) < GROUP_SPLIT_RATE:
        return ""
    ordered = sorted(m.classes, key=lambda g: -rates[g])
    counts = ", ".join(f"{g} {int(failed[groups == g].sum())} of {int((groups == g).sum())}"
                       for g in ordered)
    return f"{counts} fail: {', '.join(c for c in checks.columns if checks[c].any())}"


def maps_record(settings, maps: dict) -> dict:
    """``StudyResult.parameters["maps"]``: what was mapped and how."""
    return {"choice": (settings.maps if isinstance(settings.maps, str)
                       else [f"{bone}:{side}" for side, bone in settings.maps]),
            "bone_sides": [f"{bone}:{side}" for side, bone in maps],
            "correspondence": "BoneCorrespondence(template='mean')",
            "correction": CORRECTION, "alpha": ALPHA,
            "n_permutations": settings.n_permutations, "n_modes": N_MODES}
