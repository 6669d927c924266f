"""VertexwiseGroupTest: where on the bone the groups differ, with family-wise error control.

On corresponded shapes ``Y`` (n, m, 3) (row ``j`` of every shape is the same point of the
bone, e.g. from :class:`~sklearn_gsgw.correspondence.BoneCorrespondence`):

1. generalized Procrustes analysis (with scaling: shape; without: form), the shapes put
   back at their mean centroid size so that lengths stay in mesh units;
2. the grand mean shape ``M`` on the template's triangles and its outward unit vertex
   normals ``n_j``;
3. each subject's signed normal displacement ``d_ij = (Y_ij - M_j) . n_j`` (n, m);
4. at every vertex, the linear model ``d_j ~ covariates + group``: with ``Q_0`` the
   orthonormal basis of ``[1, C]`` and ``Q_g`` that of the group dummies after it
   (:func:`~sklearn_gsgw.stats.design.build_design`), ``R_0 = (I - Q_0 Q_0^T) d``,
   ``G = Q_g^T R_0`` and ``RSS = ||R_0||^2 - ||G||^2`` per vertex. Two groups:
   ``t = G / sqrt(RSS / df)`` (the pooled-variance two-sample t without covariates),
   signed so that positive means the second group lies further out; more groups:
   ``F = (||G||^2 / (g - 1)) / (RSS / df)``;
5. permutations (:mod:`~sklearn_gsgw.stats.permutation`): without covariates the labels
   are permuted, with covariates the design rows are (Freedman-Lane on ``R_0``); all
   relabelings are enumerated when there are at most ``n_permutations``. For each
   relabeling ``b`` the statistic at every vertex is computed as one matrix product
   ``Q[perm_b]^T R_0``, and its maximum over the vertices is kept:

   ``p_corrected_j = (1 + #{b : max_k |t_bk| >= |t_j|}) / (B + 1)``

   (``#{...} / N`` over a full enumeration), which controls the family-wise error rate
   over the m vertices (Westfall-Young / Nichols-Holmes max-statistic); the per-vertex
   permutation p uses the same relabelings. With ``correction="cluster"`` the same
   relabelings give the null of the largest cluster area instead
   (:mod:`~sklearn_gsgw.stats.clusters`), and a vertex's corrected p is its cluster's.

Why the normal displacement and not a Hotelling T^2 of the 3-D displacement per vertex:
after Procrustes alignment the tangential displacement is mostly map error (the sliding
of the correspondence along the surface), and the 3 x 3 covariance at a vertex is close to
rank one, so T^2 is unstable; the normal component is what a reader sees as "bigger" or
"flatter" and is in mm. See ``docs/correspondence.md``.
"""

from __future__ import annotations

from itertools import combinations
from numbers import Integral, Real

import numpy as np
import pandas as pd
import scipy.stats
from sklearn.base import BaseEstimator

from .._messages import listing
from .._params import Interval, Options, check_params
from .._warnings import warn
from ..io import as_mesh
from ..mesh.geometry import vertex_areas, vertex_normals
from ..procrustes import centroid_size, generalized_procrustes
from . import clusters
from .design import build_design, check_groups, check_same_index, encode_covariates
from .permutation import (
    TIE_RTOL,
    PermutationPlan,
    as_generator,
    iter_plan,
    permutation_pvalue,
    plan_permutations,
    smallest_pvalue,
)

# Relabelings per chunk: chunk * (n_vertices) statistics held at a time.
_CHUNK_ENTRIES = 1 << 22


def _as_shapes(Y, n_vertices: int) -> np.ndarray:
    Y = np.asarray(Y, dtype=np.float64)
    if Y.ndim == 2 and Y.shape[1] == 3 * n_vertices:
        Y = Y.reshape(len(Y), n_vertices, 3)
    if Y.ndim != 3 or Y.shape[1:] != (n_vertices, 3):
        raise ValueError(f"Y must have shape (n_samples, {n_vertices}, 3) (the template's "
                         f"{n_vertices} vertices) or (n_samples, {3 * n_vertices}); got "
                         f"{Y.shape}")
    finite = np.isfinite(Y).all(axis=2)
    if not finite.all():
        bad = [f"Y[{i}] ({int(np.count_nonzero(~row))} of {n_vertices} vertices)"
               for i, row in enumerate(finite) if not row.all()]
        raise ValueError(f"{listing(bad)}: non-finite coordinates (NaN or inf); drop those "
                         "shapes (and their labels) or redo their correspondence")
    return Y


def _floor_warning(plan, counts, labels_only: bool, alpha: float) -> None:
    """Warn when no corrected p can fall below ``alpha``, whatever the shapes."""
    floor = smallest_pvalue(plan, counts, labels_only)
    if floor < alpha:
        return
    sizes = " vs ".join(str(int(n)) for n in counts)
    how = (f"all {plan.n_evaluated:,} relabelings of {sizes} shapes" if plan.exact else
           f"n_permutations={plan.n_evaluated:,}")
    fix = "more shapes per group" if plan.exact else "a larger n_permutations"
    warn(f"VertexwiseGroupTest: the smallest attainable p is {floor:.3g} ({how}), not "
         f"below alpha={alpha:g}: no vertex can be significant; it needs {fix}",
         UserWarning)


def normal_displacements(Y, faces, *, scaling=True):
    """Procrustes-aligned shapes, their mean and each shape's normal displacement from it.

    Parameters
    ----------
    Y : ndarray of shape (n, m, 3)
    faces : ndarray of shape (f, 3)
        The template's triangles (for the normals of the mean).
    scaling : bool, default=True

    Returns
    -------
    aligned : ndarray of shape (n, m, 3)
        At the mean centroid size of Y (mesh units) with scaling.
    mean : ndarray of shape (m, 3)
    normals : ndarray of shape (m, 3)
        Outward unit normals of the mean on ``faces``.
    d : ndarray of shape (n, m)
        ``(aligned_ij - mean_j) . normals_j``.
    """
    gpa = generalized_procrustes(Y, scaling=scaling)
    size = float(np.mean(centroid_size(Y))) if scaling else 1.0
    aligned = gpa.aligned * size
    mean = aligned.mean(axis=0)
    normals = vertex_normals(mean, np.asarray(faces, dtype=np.int64))
    d = np.einsum("nmk,mk->nm", aligned - mean, normals)
    return aligned, mean, normals, d


def _statistic(G: np.ndarray, rss: np.ndarray, df: int, sign) -> np.ndarray:
    """t (one group column, signed) or F of the group term, per vertex (last axis)."""
    q = G.shape[-2]
    scale = np.sqrt(np.maximum(rss, 0.0) / df)
    with np.errstate(divide="ignore", invalid="ignore"):
        if q == 1:
            out = sign * G[..., 0, :] / scale
        else:
            out = (np.sum(G**2, axis=-2) / q) / (scale**2)
    return np.where(scale > 0, out, 0.0)


class VertexwiseGroupTest(BaseEstimator):
    """Per-vertex test of a group difference in shape, family-wise error controlled.

    See the module docstring for the model: Procrustes alignment, the signed normal
    displacement from the grand mean, a per-vertex linear model with a t (two groups) or F
    statistic, and max-statistic permutation p-values corrected over the vertices.

    Parameters
    ----------
    n_permutations : int, default=1000
        Monte-Carlo relabelings, unless there are fewer distinct ones (then all).
    scaling : bool, default=True
        Procrustes with scaling (shape, size removed) or without (form).
    alpha : float, default=0.05
        Level of ``significant_`` (corrected p below it).
    correction : {"max", "cluster", "tfce"}, default="max"
        Family-wise correction: the maximum statistic over the vertices, the largest
        area of a connected region beyond ``cluster_threshold`` (cluster-extent), or the
        maximum threshold-free cluster enhancement (:func:`~sklearn_gsgw.stats.clusters.tfce`
        of the t or F map on the template's edges, the areas of the mean shape).
    cluster_threshold : float or None, default=None
        Threshold on ``|t|`` (or F) that forms the clusters; None: the two-sided 1 % point
        of the t distribution with ``df_resid_`` degrees of freedom (the upper 1 % point
        of F for more groups).
    tfce_step : float, default=0.5
        The threshold step ``dh`` of ``correction="tfce"``.
    random_state : None, int, numpy Generator or RandomState, default=None
    alpha_warning : bool, default=True
        Warn (``UserWarning``) from ``fit`` when the smallest p the relabelings can give
        is not below ``alpha`` (2 vs 2 subjects: 1/3), so that no vertex can be
        significant; a caller that reports it otherwise (the study's notes) turns it off.

    Attributes
    ----------
    effect_ : ndarray of shape (m,) or (n_pairs, m)
        Two groups: the difference of the (covariate-adjusted) group means of the normal
        displacement, second class minus first, in mesh units (positive: the second group's
        surface lies further out). More groups: one row per pair of ``pairs_``.
    statistic_ : ndarray of shape (m,)
        t (two groups) or F per vertex.
    pvalue_ : ndarray of shape (m,)
        Per-vertex permutation p (uncorrected), two-sided for t.
    pvalue_corrected_ : ndarray of shape (m,)
        Max-statistic permutation p, family-wise error controlled over the m vertices
        (``correction="cluster"``: the p of the vertex's cluster, 1 outside clusters).
    clusters_ : DataFrame or None
        ``correction="cluster"``: one row per cluster: ``cluster``, ``sign`` (+1/-1; +1
        for F), ``n_vertices``, ``area`` (mesh units squared), ``pvalue``.
    cluster_labels_ : ndarray of shape (m,) or None
        Cluster of each vertex (-1: none).
    threshold_ : float or None
        The cluster-forming threshold used.
    tfce_ : ndarray of shape (m,) or None
        ``correction="tfce"``: the enhanced map (signed), whose maximum is permuted.
    significant_ : ndarray of bool, shape (m,)
        ``pvalue_corrected_ < alpha``.
    null_max_ : ndarray of shape (``n_permutations_``,)
        ``max_j |t_j|`` (or F) under each relabeling.
    mean_shape_ : ndarray of shape (m, 3)
        The Procrustes grand mean (mesh units with scaling).
    normals_ : ndarray of shape (m, 3)
    group_means_ : ndarray of shape (n_groups, m, 3)
        Mean aligned shape of each group.
    displacement_ : ndarray of shape (n_samples, m)
        The normal displacements ``d``.
    aligned_ : ndarray of shape (n_samples, m, 3)
    faces_ : ndarray of shape (f, 3)
        The template's triangles.
    classes_, group_counts_, pairs_ : the sorted labels, their counts, the pairs of
        ``effect_`` (None for two groups).
    n_permutations_, exact_ : relabelings evaluated, and whether they were all of them.
    df_resid_ : int

    See Also
    --------
    sklearn_gsgw.correspondence.BoneCorrespondence : The corresponded shapes ``Y``.
    GroupShapeTest : One test of the whole shape, on descriptors or shape-model scores.
    sklearn_gsgw.study.map_figures.plot_effect_map : ``effect_`` drawn on ``mean_shape_``.

    Examples
    --------
    Twelve noisy unit spheres (162 corresponding vertices, radius noise 0.005), the six
    of group B with a bump of 0.05 planted on the north cap:

    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.stats import VertexwiseGroupTest
    >>> sphere = make_icosphere(2)
    >>> V = np.asarray(sphere.vertices)
    >>> bump = np.exp(-6.0 * (1.0 - V[:, 2]))  # 1 at the north pole, 0.0025 on the equator
    >>> y = np.repeat(["A", "B"], 6)
    >>> rng = np.random.default_rng(0)
    >>> radii = 1.0 + 0.005 * rng.standard_normal((12, len(V)))
    >>> planted = (radii + 0.05 * bump * (y == "B")[:, None])[:, :, None] * V
    >>> test = VertexwiseGroupTest().fit(planted, y, template=sphere)
    >>> test.effect_.shape, test.pvalue_corrected_.shape, test.classes_.tolist()
    ((162,), (162,), ['A', 'B'])
    >>> test.n_permutations_, test.exact_  # all the relabelings of 6 + 6 subjects
    (924, True)

    The significant vertices all lie on the cap, where group B is further out:

    >>> int(test.significant_.sum()), f"{test.significant_.mean():.0%} of the vertices"
    (10, '6% of the vertices')
    >>> cap = V[:, 2] > 0.8
    >>> bool(np.all(cap[test.significant_]) and np.all(test.effect_[test.significant_] > 0))
    True

    At the pole the effect is 0.04 of the 0.05 planted: the alignment takes the rest
    into the size and the position it removes:

    >>> pole = int(np.argmax(V[:, 2]))
    >>> bool(test.significant_[pole]), round(float(test.effect_[pole]), 2)
    (True, 0.04)

    Without the bump no vertex is significant, although seven have an uncorrected
    permutation p below 0.05 (the false positives the correction over the vertices
    removes):

    >>> null = VertexwiseGroupTest().fit(radii[:, :, None] * V, y, template=sphere)
    >>> int(null.significant_.sum()), int(np.sum(null.pvalue_ < 0.05))
    (0, 7)
    """

    _constraints = {
        "n_permutations": [Interval(Integral, 1, None, closed="left")],
        "scaling": ["boolean"],
        "alpha": [Interval(Real, 0, 1, closed="neither")],
        "correction": [Options({"max", "cluster", "tfce"})],
        "cluster_threshold": [Interval(Real, 0, None, closed="neither"), None],
        "tfce_step": [Interval(Real, 0, None, closed="neither")],
        "random_state": ["random_state", np.random.Generator],
        "alpha_warning": ["boolean"],
    }

    def __init__(self, *, n_permutations=1000, scaling=True, alpha=0.05, correction="max",
                 cluster_threshold=None, tfce_step=0.5, random_state=None,
                 alpha_warning=True):
        self.n_permutations = n_permutations
        self.scaling = scaling
        self.alpha = alpha
        self.correction = correction
        self.cluster_threshold = cluster_threshold
        self.tfce_step = tfce_step
        self.random_state = random_state
        self.alpha_warning = alpha_warning

    def fit(self, Y, y, *, template, covariates=None):
        """Test every vertex.

        Parameters
        ----------
        Y : array-like of shape (n_samples, m, 3) or (n_samples, 3 m)
            Corresponded shapes (``BoneCorrespondence().fit_transform(meshes)``).
        y : array-like of shape (n_samples,)
            Group labels.
        template : mesh-like
            The template whose m vertices Y holds (its triangles give the normals and the
            surface of the maps), e.g. ``BoneCorrespondence.template_``.
        covariates : array-like or DataFrame of shape (n_samples, c), optional
            As in :class:`~sklearn_gsgw.stats.GroupShapeTest` (Freedman-Lane).

        Returns
        -------
        self

        Warns
        -----
        UserWarning
            With ``alpha_warning``, when the smallest p the relabelings can give is not
            below ``alpha`` (2 vs 2: 1/3; or too few ``n_permutations``), so that no vertex
            can be significant.
        """
        check_params(self)
        check_same_index(y=y, covariates=covariates)
        template = as_mesh(template, name="template")
        Y = _as_shapes(Y, template.n_vertices)
        classes, codes, counts = check_groups(y, cv_hint=False)
        if len(codes) != len(Y):
            raise ValueError(f"y has {len(codes)} labels but Y has {len(Y)} shapes")
        encoded = encode_covariates(covariates, len(codes))
        design = build_design(codes, len(classes), encoded)
        aligned, mean, normals, d = normal_displacements(Y, template.faces,
                                                         scaling=bool(self.scaling))
        self._cluster_setup(np.asarray(template.faces, dtype=np.int64), mean, design,
                            len(classes))
        self._test(d, codes, counts, design, labels_only=encoded.n_columns == 0)
        if self.alpha_warning:
            _floor_warning(PermutationPlan(self.exact_, self.n_permutations_), counts,
                           encoded.n_columns == 0, self.alpha)
        self.effect_, self.pairs_ = _effects(d, codes, classes, design)
        self.mean_shape_, self.normals_, self.aligned_ = mean, normals, aligned
        self.displacement_ = d
        self.group_means_ = np.stack([aligned[codes == k].mean(axis=0)
                                      for k in range(len(classes))])
        self.faces_ = np.asarray(template.faces).copy()
        self.classes_, self.group_counts_ = classes, counts
        self.df_resid_ = design.df_resid
        self.significant_ = self.pvalue_corrected_ < self.alpha
        return self

    def _cluster_setup(self, faces, mean, design, n_groups):
        """Edges, vertex areas and the threshold of the cluster correction (or None)."""
        self.threshold_ = None
        self._cluster = None
        if self.correction == "tfce":
            self._cluster = (clusters.template_edges(faces), vertex_areas(mean, faces),
                             n_groups == 2)
            return
        if self.correction != "cluster":
            return
        threshold = self.cluster_threshold
        if threshold is None:
            threshold = (scipy.stats.t.ppf(0.995, design.df_resid) if n_groups == 2 else
                         scipy.stats.f.ppf(0.99, n_groups - 1, design.df_resid))
        self.threshold_ = float(threshold)
        self._cluster = (clusters.template_edges(faces), vertex_areas(mean, faces),
                         n_groups == 2)

    def _test(self, d, codes, counts, design, *, labels_only):
        R0 = d - design.reduced @ (design.reduced.T @ d)
        ss0 = np.sum(R0**2, axis=0)
        dummy = (codes == 1).astype(np.float64)
        sign = np.sign(design.group[:, 0] @ dummy) if design.group.shape[1] == 1 else 1.0
        observed = self._statistics(R0, ss0, design, np.arange(len(codes))[None], sign)[0]
        extreme = np.abs(observed)
        plan = plan_permutations(codes, counts, self.n_permutations, labels_only)
        rng = as_generator(self.random_state)
        chunk = max(1, _CHUNK_ENTRIES // max(d.shape[1], 1))
        above = np.zeros(d.shape[1], dtype=np.int64)
        maxima, extents = [], []
        for perms in iter_plan(plan, codes, labels_only, rng, chunk):
            signed = self._statistics(R0, ss0, design, perms, sign)
            null = np.abs(signed)
            above += np.count_nonzero(null >= extreme - TIE_RTOL * extreme, axis=0)
            maxima.append(null.max(axis=1))
            if self.correction == "cluster":
                edges, areas, two_sided = self._cluster
                extents.append([clusters.max_extent(row, self.threshold_, edges, areas,
                                                    two_sided) for row in signed])
            elif self.correction == "tfce":
                edges, areas, two_sided = self._cluster
                extents.append([np.abs(clusters.tfce(row, edges, areas, self.tfce_step,
                                                     two_sided)).max() for row in signed])
        null_max = np.concatenate(maxima)
        self.statistic_ = observed
        self.pvalue_ = np.array([permutation_pvalue(int(k), plan) for k in above])
        self.pvalue_corrected_ = _exceedance_pvalues(null_max, extreme, plan)
        self.null_max_ = null_max
        self.n_permutations_, self.exact_ = int(plan.n_evaluated), bool(plan.exact)
        self.clusters_ = self.cluster_labels_ = self.tfce_ = None
        if self.correction == "cluster":
            self._cluster_results(observed, np.concatenate(extents), plan)
        elif self.correction == "tfce":
            edges, areas, two_sided = self._cluster
            self.tfce_ = clusters.tfce(observed, edges, areas, self.tfce_step, two_sided)
            self.null_tfce_ = np.concatenate(extents)
            self.pvalue_corrected_ = _exceedance_pvalues(self.null_tfce_, np.abs(self.tfce_),
                                                         plan)

    def _cluster_results(self, observed, null_extent, plan):
        edges, areas, two_sided = self._cluster
        labels = clusters.cluster_labels(observed, self.threshold_, edges, two_sided)
        extent = clusters.cluster_extents(labels, areas)
        pvalues = _exceedance_pvalues(null_extent, extent, plan)
        rows = [(k, int(np.sign(observed[labels == k][0])) if two_sided else 1,
                 int(np.count_nonzero(labels == k)), float(extent[k]), float(pvalues[k]))
                for k in range(len(extent))]
        self.clusters_ = pd.DataFrame(rows, columns=["cluster", "sign", "n_vertices", "area",
                                                     "pvalue"])
        self.cluster_labels_ = labels
        self.null_extent_ = null_extent
        self.pvalue_corrected_ = np.where(labels >= 0, pvalues[np.maximum(labels, 0)]
                                          if len(pvalues) else 1.0, 1.0)

    @staticmethod
    def _statistics(R0, ss0, design, perms, sign) -> np.ndarray:
        """The statistic at every vertex under each relabeling (b, m)."""
        Q0 = design.reduced[perms]  # (b, n, k0)
        Qg = design.group[perms]  # (b, n, q)
        b, n, q = Qg.shape
        G = (Qg.transpose(0, 2, 1).reshape(b * q, n) @ R0).reshape(b, q, -1)
        rss = ss0 - np.sum(G**2, axis=1)
        if Q0.shape[2] > 1:  # covariates: the permuted reduced model explains some of R0
            A = (Q0.transpose(0, 2, 1).reshape(-1, n) @ R0).reshape(b, Q0.shape[2], -1)
            rss = rss - np.sum(A**2, axis=1)
        return _statistic(G, rss, design.df_resid, sign)


def _exceedance_pvalues(null: np.ndarray, observed: np.ndarray, plan) -> np.ndarray:
    """Permutation p of each observed value against one null (ties within TIE_RTOL)."""
    exceed = len(null) - np.searchsorted(np.sort(null), observed - TIE_RTOL * observed)
    return np.array([permutation_pvalue(int(k), plan) for k in exceed])


def _effects(d, codes, classes, design):
    """Adjusted group-mean differences of d: (m,) for two groups, else (pairs, m)."""
    g = len(classes)
    dummies = (codes[:, None] == np.arange(1, g)[None, :]).astype(np.float64)
    QgD = design.group.T @ dummies  # (q, g - 1)
    beta = np.linalg.solve(QgD, design.group.T @ d)  # dummy coefficients (g - 1, m)
    coefficients = np.vstack([np.zeros((1, d.shape[1])), beta])
    if g == 2:
        return coefficients[1], None
    pairs = list(combinations(range(g), 2))
    effect = np.stack([coefficients[b] - coefficients[a] for a, b in pairs])
    return effect, [tuple(classes[[a, b]].tolist()) for a, b in pairs]
