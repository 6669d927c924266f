"""BoneCorrespondence: meshes in, the template's points on every subject out."""

from __future__ import annotations

import os
from functools import partial
from numbers import Integral, Real
from typing import NamedTuple

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from .._parallel import parallel_map
from .._params import Interval, Options, check_params
from .._warnings import warn
from ..io import as_mesh, load_mesh
from ..mesh import TriMesh, check_mesh
from ..procrustes import similarity_procrustes
from . import pairwise, qc
from ._geometry import boundary_edges
from .nonrigid import SmoothDeformation
from .template import mean_shape, medoid_index, remeshed, typical_size


class CorrespondenceWarning(UserWarning):
    """Some correspondences failed a quality check (see ``BoneCorrespondence.qc_``).

    Issued by :meth:`BoneCorrespondence.fit` (and ``fit_transform``) with
    ``qc_warning=True``, naming the meshes that fail a check of
    :mod:`~sklearn_gsgw.correspondence.qc`, worst first, and what to check. A
    :class:`UserWarning`, so ``warnings`` filters on either class select it.

    See Also
    --------
    BoneCorrespondence : Its ``qc_`` holds the checks of every mesh.
    mirror_mesh : Turns a left bone into a right one.

    Examples
    --------
    A left trapezium given against a right template: its mirror image fits better, so
    the fit warns and names it:

    >>> import warnings
    >>> from sklearn_gsgw.correspondence import BoneCorrespondence, CorrespondenceWarning
    >>> from sklearn_gsgw.datasets import make_carpal_cohort
    >>> cohort = make_carpal_cohort(n_female=1, n_male=1, n_vertices=302, bones=["tpm"])
    >>> right = cohort[cohort.side == "R"].mesh.iloc[0]
    >>> left = cohort[cohort.side == "L"].mesh.iloc[0]
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always", CorrespondenceWarning)
    ...     model = BoneCorrespondence(template=right).fit([left])
    >>> [w.category.__name__ for w in caught]
    ['CorrespondenceWarning']
    >>> message = str(caught[0].message)
    >>> message.split(" (")[0]
    '1 of 1 correspondences failed a quality check: 90001_tpm_L'
    >>> "mirrored?" in message, model.qc_.orientation_ok.tolist()
    (True, [False])
    >>> issubclass(CorrespondenceWarning, UserWarning)
    True

    A filter can make it an error, to stop a script at a failed check:

    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("error", CorrespondenceWarning)
    ...     BoneCorrespondence(template=right).fit([left])
    Traceback (most recent call last):
        ...
    sklearn_gsgw.correspondence.estimator.CorrespondenceWarning: 1 of 1 correspondences failed...

    ``qc_warning=False`` leaves the failures to ``qc_`` alone:

    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always", CorrespondenceWarning)
    ...     quiet = BoneCorrespondence(template=right, qc_warning=False).fit([left])
    >>> len(caught), quiet.qc_.orientation_ok.tolist()
    (0, [False])
    """


def _as_items(X, who: str) -> list:
    """``X`` as a non-empty list of mesh-like items, or a ValueError saying what is wrong."""
    if hasattr(X, "columns"):
        raise ValueError(f"{who} expects a list of meshes, got a table; pass one column, "
                         f"e.g. table['mesh'].tolist()")
    if isinstance(X, (str, bytes, dict, os.PathLike, TriMesh)) or hasattr(X, "vertices"):
        raise ValueError(f"{who} expects a list of meshes, got a single "
                         f"{type(X).__name__}; wrap it in a list")
    if isinstance(X, np.ndarray) and X.dtype != object:
        raise ValueError(f"{who} expects a list of meshes, got a numeric array of shape "
                         f"{X.shape}")
    try:
        items = list(X)
    except TypeError:
        raise ValueError(f"{who} expects a list of meshes, got {type(X).__name__}") from None
    if not items:
        raise ValueError(f"{who} expects a non-empty list of meshes, got an empty one")
    return items


def _load(item, label: str) -> TriMesh:
    """One input item as a checked, closed TriMesh, named after its file, its own name, or
    ``label`` (``"X[3]"``, ``"template"``)."""
    if isinstance(item, (str, os.PathLike)):
        mesh = load_mesh(item)
    else:
        try:
            mesh = as_mesh(item, name=label)
        except TypeError as exc:  # as_mesh's message starts with the label already
            raise ValueError(str(exc)) from exc
    if mesh.name in ("", "mesh"):
        mesh = TriMesh(mesh.vertices, mesh.faces, label)
    mesh, _ = check_mesh(mesh)
    open_edges = boundary_edges(np.asarray(mesh.faces))
    if open_edges:
        raise ValueError(
            f"{mesh.name}: the surface is open ({open_edges} boundary edges), and "
            f"BoneCorrespondence needs closed surfaces: a cut shaft (radius, ulna) cut at "
            f"different lengths has no common extent to map. Close the hole (cap the cut) "
            f"or map closed bones only")
    return mesh


def _map_one(task, *, template: pairwise.Surface, template_mesh: TriMesh, params: dict,
             with_qc: bool, polished: bool):
    """(PairFit, QC record or None) of one input item (runs in a worker).

    ``task`` is ``(index, item, earlier)``: ``item`` an input item, or a
    :class:`_Subject` already loaded and prepared; ``earlier`` None or ``(fit, onto)``:
    the subject's fit onto a template in the same pose and the similarity of this
    template onto that one (then only the polish and the projection run,
    :func:`~.pairwise.refit`); ``polished`` False leaves out the polish of a first pass
    (:func:`~.pairwise.register`).
    """
    index, item, earlier = task
    mesh, subject = (item if isinstance(item, _Subject)
                     else _Subject.of(_load(item, f"X[{index}]")))
    deformation = (SmoothDeformation(template_mesh) if params["refine"] == "nonrigid"
                   else None)
    if earlier is None:
        fit = pairwise.register(template, subject, init=params["init"],
                                start_angle=params["start_angle"], deformation=deformation,
                                check_orientation=params["check_orientation"],
                                polished=polished)
    else:
        fit = pairwise.refit(template, subject, earlier[0],
                             earlier[0].transform.compose(earlier[1]),
                             deformation=deformation)
    return fit, (qc.qc_row(mesh.name, fit, template, subject) if with_qc else None)


class _Subject(NamedTuple):
    """A loaded input mesh and its :class:`~.pairwise.Surface`, prepared once for the
    medoid and both passes of a mean template."""

    mesh: TriMesh
    surface: pairwise.Surface

    @classmethod
    def of(cls, mesh: TriMesh) -> _Subject:
        return cls(mesh, pairwise.Surface.of(mesh.vertices, mesh.faces))


class BoneCorrespondence(TransformerMixin, BaseEstimator, auto_wrap_output_keys=None):
    """Dense correspondence of bone surfaces: the template's vertices found on each subject.

    ``fit(meshes)`` chooses the template; ``transform(meshes)`` returns, for every
    template vertex, the corresponding point on each subject's surface, in the subject's
    own coordinates (an array (n, m, 3)). For each subject:

    1. a similarity ``x -> s R x + t`` (rotation, translation and scale) takes the template
       onto the subject: symmetric, area-weighted ICP from the meshes' common frame (the
       scanner's coordinates: the identity rotation, centroids matched, ``s =
       sqrt(area_S / area_T)``) and from rotations of it by ``+-start_angle`` degrees about
       each axis, the best run to convergence by point-to-plane Gauss-Newton steps; with
       ``init="auto"`` the principal-axes alignments are tried too and used when they fit
       clearly better (meshes given in different frames);
    2. optionally (``refine="nonrigid"``) a smooth deformation of the template onto the
       subject;
    3. each template vertex goes to its closest point on the subject surface.

    The maths, the QC and the assumptions are in ``docs/correspondence.md``.

    Parameters
    ----------
    template : {"mean", "medoid"} or mesh-like, default="mean"
        A mesh (a path or anything :func:`~sklearn_gsgw.io.as_mesh` accepts) is used as it
        is: its vertices are the output's m points. ``"medoid"``: the input mesh closest
        to the others, remeshed to about ``n_vertices``; ``"mean"``: the medoid refined
        once into the mean shape of the cohort (see
        :mod:`~sklearn_gsgw.correspondence.template`). A mesh whose length
        ``sqrt(area / median area)`` is outside 0.5-2 (another unit, such as metres
        among millimetres) is never the medoid and is left out of the mean shape, unless
        no mesh is of typical size; it is still mapped, and fails the ``scale`` check.
    n_vertices : int, default=5000
        Vertices of a medoid or mean template (a mesh with fewer keeps its own).
    init : {"auto", "frame"}, default="auto"
        "frame" trusts the common frame (with the rotated starts); "auto" also tries the
        principal axes.
    start_angle : float, default=40.0
        Degrees of the rotated starts around the common frame.
    refine : {None, "nonrigid"}, default=None
        None: the similarity then the projection. "nonrigid": a smooth deformation of the
        template before the projection (:mod:`~sklearn_gsgw.correspondence.nonrigid`;
        slower).
    check_orientation : bool, default=True
        Also fit the mirror image of each subject, for ``qc_["orientation_ok"]``.
    qc_warning : bool, default=True
        Warn from ``fit`` (CorrespondenceWarning) naming the meshes that fail a check;
        False leaves them to ``qc_`` alone (for a caller that reports them itself).
    n_jobs : int or None, default=None
        Parallel workers over the meshes (:func:`~sklearn_gsgw._parallel.parallel_map`).
    verbose : int, default=0
        > 0 shows a progress bar.

    Attributes
    ----------
    template_ : TriMesh
        The template actually used (m vertices).
    n_vertices_ : int
        m.
    qc_ : DataFrame
        One row per fitted mesh: ``mesh`` (name), ``residual``, ``ambiguity``,
        ``orientation_ok``, ``coverage`` (see :mod:`~sklearn_gsgw.correspondence.qc`),
        ``frame`` ("common" or "principal-axes"), ``scale`` and ``rotation_degrees`` of the
        similarity template -> subject, ``pose_deviation`` (degrees from the cohort's
        pose) and ``relative_scale`` (the scale over the cohort's median).
    template_index_ : int or None
        Position of the medoid among the fitted meshes (None for a given template).
    pose_reference_ : ndarray of shape (3, 3) or None
        The cohort's pose (:func:`~sklearn_gsgw.correspondence.qc.cohort_pose`): the
        rotation template -> subject that the most fitted meshes share; None when they
        share none. ``transform`` measures ``pose_deviation`` from it.
    median_scale_ : float
        The median scale of the fitted meshes' similarities (``relative_scale``).

    Warns
    -----
    CorrespondenceWarning
        From ``fit`` (with ``qc_warning``), naming the meshes with ``residual > 0.05``,
        ``ambiguity > 0.97``, ``coverage < 0.9``, ``orientation_ok`` False,
        ``pose_deviation > 90`` or ``relative_scale`` outside 0.5-2, worst first
        (:func:`~sklearn_gsgw.correspondence.qc.qc_failures`).

    See Also
    --------
    mirror_mesh : Turns a left bone into a right one before the map.
    sklearn_gsgw.shape_model.ShapeModel : The shape model of the corresponding points.
    sklearn_gsgw.stats.VertexwiseGroupTest : Where on the template the groups differ.

    Examples
    --------
    Four synthetic right trapezia of 302 vertices, mapped by a mean template of 200
    vertices: 200 corresponding points on each bone, in its own coordinates, and one QC
    row per bone (read here from ``qc_``, so ``qc_warning=False``):

    >>> from sklearn_gsgw.correspondence import BoneCorrespondence, mirror_mesh
    >>> from sklearn_gsgw.datasets import make_carpal_cohort
    >>> cohort = make_carpal_cohort(n_female=2, n_male=2, n_vertices=302, bones=["tpm"])
    >>> rights = cohort[cohort.side == "R"].mesh.tolist()
    >>> model = BoneCorrespondence(n_vertices=200, qc_warning=False)
    >>> points = model.fit_transform(rights)
    >>> points.shape, model.template_.name, model.n_vertices_
    ((4, 200, 3), 'mean shape', 200)
    >>> list(model.qc_.columns)  # doctest: +NORMALIZE_WHITESPACE
    ['mesh', 'residual', 'ambiguity', 'orientation_ok', 'coverage', 'frame', 'scale',
     'rotation_degrees', 'pose_deviation', 'relative_scale']
    >>> model.qc_.mesh.tolist()
    ['90001_tpm_R', '90002_tpm_R', '90003_tpm_R', '90004_tpm_R']
    >>> bool((model.qc_.residual < 0.05).all()), bool((model.qc_.coverage > 0.9).all())
    (True, True)

    ``transform`` maps new bones onto the same template. A left bone given as it is fails
    the orientation check; mirrored first, it passes:

    >>> left = cohort[cohort.side == "L"].mesh.iloc[0]
    >>> points, table = model.transform_with_qc([left, mirror_mesh(left)])
    >>> points.shape
    (2, 200, 3)
    >>> table.mesh.tolist(), table.orientation_ok.tolist()
    (['90001_tpm_L', '90001_tpm_L (mirrored)'], [False, True])
    """

    _constraints = {
        "template": [Options({"mean", "medoid"}), object],
        "n_vertices": [Interval(Integral, 100, None, closed="left")],
        "init": [Options({"auto", "frame"})],
        "start_angle": [Interval(Real, 0, 90, closed="both")],
        "refine": [Options({"nonrigid"}), None],
        "check_orientation": ["boolean"],
        "qc_warning": ["boolean"],
        "n_jobs": [Integral, None],
        "verbose": ["verbose"],
    }

    def __init__(self, *, template="mean", n_vertices=5000, init="auto", start_angle=40.0,
                 refine=None, check_orientation=True, qc_warning=True, n_jobs=None,
                 verbose=0):
        self.template = template
        self.n_vertices = n_vertices
        self.init = init
        self.start_angle = start_angle
        self.refine = refine
        self.check_orientation = check_orientation
        self.qc_warning = qc_warning
        self.n_jobs = n_jobs
        self.verbose = verbose

    def _params(self) -> dict:
        return {"init": self.init, "start_angle": float(self.start_angle),
                "refine": self.refine, "check_orientation": bool(self.check_orientation)}

    def _map(self, items, template_mesh: TriMesh, desc: str, *, earlier=None,
             first_pass: bool = False):
        """The PairFit of every item and their QC records (None for a ``first_pass``: the
        poses and points a second template starts from, not polished)."""
        surface = pairwise.Surface.of(template_mesh.vertices, template_mesh.faces)
        task = partial(_map_one, template=surface, template_mesh=template_mesh,
                       params=self._params(), with_qc=not first_pass,
                       polished=not first_pass)
        earlier = [None] * len(items) if earlier is None else earlier
        results = parallel_map(task, list(zip(range(len(items)), items, earlier,
                                              strict=True)),
                               n_jobs=self.n_jobs, verbose=self.verbose, desc=desc)
        return [fit for fit, _ in results], [row for _, row in results]

    def _qc_table(self, fits, rows) -> pd.DataFrame:
        table = pd.DataFrame(rows, columns=qc.QC_COLUMNS)
        return qc.cohort_columns(table, _rotations(fits), self.pose_reference_,
                                 self.median_scale_)

    @staticmethod
    def _points(fits) -> np.ndarray:
        return np.stack([fit.points for fit in fits]) if fits else np.empty((0, 0, 3))

    def _choose_template(self, items) -> tuple[TriMesh, int | None, list]:
        """The template, the medoid's position (or None) and the items to map: the
        prepared subjects when the medoid was chosen from them, else the items."""
        if not (isinstance(self.template, str) and self.template in ("mean", "medoid")):
            return _load(self.template, "template"), None, items
        subjects = [_Subject.of(_load(item, f"X[{i}]")) for i, item in enumerate(items)]
        index = medoid_index([subject.surface for subject in subjects])
        return remeshed(subjects[index].mesh, int(self.n_vertices)), index, subjects

    def fit(self, X, y=None):
        """Choose the template and map the meshes (their QC goes to ``qc_``).

        Parameters
        ----------
        X : list of meshes
            Paths, :class:`~sklearn_gsgw.mesh.TriMesh` objects, ``(vertices, faces)``
            pairs or any mesh :func:`~sklearn_gsgw.io.as_mesh` accepts; closed surfaces.
        y : None
            Ignored.

        Returns
        -------
        self
        """
        self._fit_points(X)
        return self

    def _fit_points(self, X) -> np.ndarray:
        check_params(self)
        items = _as_items(X, "BoneCorrespondence")
        template, index, items = self._choose_template(items)
        earlier = None
        if self.template == "mean":
            # the mean shape lies on the medoid: its maps start from the medoid's poses;
            # the mean is made of the maps in the cohort's pose (not a blend of turned ones)
            # and of typical size (not at a mean centroid size that mixes units)
            first, _ = self._map(items, template, "correspondence (medoid)",
                                 first_pass=True)
            used = (qc.in_cohort_pose(_rotations(first))
                    & typical_size([subject.surface for subject in items]))
            medoid, template = template, mean_shape(template, self._points(first)[used])
            onto = similarity_procrustes(np.asarray(template.vertices),
                                         np.asarray(medoid.vertices))
            earlier = [(fit, onto) for fit in first]
        fits, rows = self._map(items, template, "correspondence", earlier=earlier)
        self.template_, self.template_index_ = template, index
        self.n_vertices_ = template.n_vertices
        self.pose_reference_ = qc.cohort_pose(_rotations(fits))
        self.median_scale_ = float(np.median([fit.transform.scale for fit in fits]))
        self.qc_ = self._qc_table(fits, rows)
        if self.qc_warning:
            _warn_qc(self.qc_)
        return self._points(fits)

    def fit_transform(self, X, y=None):
        """``fit(X).transform(X)``, mapping each mesh once.

        Returns
        -------
        ndarray of shape (n_meshes, ``n_vertices_``, 3)
        """
        return self._fit_points(X)

    def transform(self, X):
        """The template's vertices found on each mesh.

        Parameters
        ----------
        X : list of meshes

        Returns
        -------
        ndarray of shape (n_meshes, ``n_vertices_``, 3)
            ``out[k, i]``: the point of mesh k that corresponds to template vertex i, on
            its surface, in its coordinates.
        """
        return self.transform_with_qc(X)[0]

    def transform_with_qc(self, X):
        """:meth:`transform` and the QC table of the meshes mapped (as ``qc_``)."""
        check_is_fitted(self, "template_")
        fits, rows = self._map(_as_items(X, "BoneCorrespondence"), self.template_,
                               "correspondence")
        return self._points(fits), self._qc_table(fits, rows)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        tags.non_deterministic = False
        return tags


def _rotations(fits) -> np.ndarray:
    return np.stack([fit.transform.rotation for fit in fits]) if fits else np.empty((0, 3, 3))


def _warn_qc(table: pd.DataFrame) -> None:
    failed = qc.qc_failures(table)
    bad = table[failed.any(axis=1)].sort_values("residual", ascending=False)
    if bad.empty:
        return
    shown = "; ".join(f"{row.mesh} ({_failure_text(row, failed.loc[row.Index])})"
                      for row in bad.head(5).itertuples())
    more = f" and {len(bad) - 5} more" if len(bad) > 5 else ""
    warn(f"{len(bad)} of {len(table)} correspondences failed a quality check: {shown}"
         f"{more}. Check the side (mirror_mesh for left bones), the frame (a mesh turned "
         f"by about 180 degrees from the cohort's pose is a half-turned map; "
         f"init='frame' keeps meshes that share the scanner's frame in it), the units "
         f"and the surface; see BoneCorrespondence.qc_", CorrespondenceWarning)


def _failure_text(row, failed) -> str:
    """The values of one QC row, the failed checks first."""
    text = {"residual": f"residual {row.residual:.3f}",
            "ambiguity": f"ambiguity {row.ambiguity:.2f}",
            "coverage": f"coverage {row.coverage:.2f}",
            "orientation": "mirrored?",
            "pose": f"turned {row.pose_deviation:.0f} degrees from the cohort's pose",
            "scale": f"{row.relative_scale:.3g} times the cohort's median size"}
    first = [text[check] for check in text if failed[check]]
    rest = [text[check] for check in ("residual", "ambiguity", "coverage")
            if not failed[check]]
    return ", ".join(first + rest)
