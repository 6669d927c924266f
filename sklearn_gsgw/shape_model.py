"""ShapeModel: generalized Procrustes analysis and PCA, the statistical shape model.

Corresponded shapes (n configurations of the same m points, e.g. the output of
:class:`~sklearn_gsgw.correspondence.BoneCorrespondence`) are superimposed by generalized
Procrustes analysis (:func:`~sklearn_gsgw.procrustes.generalized_procrustes`): centred,
with ``scaling`` divided by their centroid size ``CS = sqrt(sum_j ||x_j - c||^2)`` (kept
as ``centroid_size_``), rotated onto the consensus. The Procrustes coordinates minus the
mean shape, flattened to ``(n, d m)``, go through a PCA: its components are the modes of
variation of the shape model, and the scores ``transform`` returns are the shape
variables of geometric morphometrics. Fed to :class:`~sklearn_gsgw.stats.GroupShapeTest`
they give the Procrustes (M)ANOVA of a group difference in shape.
"""

from __future__ import annotations

import os
from numbers import Integral, Real

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from ._params import Interval, check_params
from .procrustes import align_to, centroid_size, generalized_procrustes

__all__ = ["ShapeModel"]


def _refuse_meshes(X) -> None:
    """A ValueError naming the first mesh or mesh file of a sequence given as X."""
    if isinstance(X, (list, tuple)):
        items = X
    elif getattr(getattr(X, "dtype", None), "kind", "") == "O" and np.ndim(X) == 1:
        items = list(X)  # an object array or Series, e.g. a mesh table's "mesh" column
    else:
        return
    for i, item in enumerate(items):
        if isinstance(item, (str, os.PathLike)):
            what = f"a mesh file ({item!s})"
        elif hasattr(item, "vertices") and hasattr(item, "faces"):
            what = f"a mesh ({type(item).__name__})"
        else:
            continue
        raise ValueError(f"X[{i}]: {what}, not corresponded points; ShapeModel takes "
                         "shapes of shape (n, m, 3), e.g. "
                         "BoneCorrespondence().fit_transform(meshes)")


class ShapeModel(TransformerMixin, BaseEstimator):
    """Statistical shape model: Procrustes superimposition, then PCA of the coordinates.

    Parameters
    ----------
    n_components : int, float or None, default=None
        Modes kept: an int ``k``; a float in (0, 1): the fewest modes whose explained
        variance reaches that fraction; None: all ``min(n - 1, d m)``.
    scaling : bool, default=True
        Remove size (shape space, unit centroid size) or keep it (form space, mesh units).
    n_dims : int, default=3
        Coordinates per point ``d``: a 2-D input (n, d m) holds the points' coordinates
        ``x_1, y_1, z_1, x_2, ...``.

    Attributes
    ----------
    mean_shape_ : ndarray of shape (m, d)
        The Procrustes consensus (unit centroid size with scaling).
    centroid_size_ : ndarray of shape (n_samples,)
        Centroid sizes of the fitted shapes, in mesh units.
    mean_centroid_size_ : float
        Their mean; ``mean_shape_ * mean_centroid_size_`` is the mean shape in mesh units.
    aligned_ : ndarray of shape (n_samples, m, d)
        The fitted shapes' Procrustes coordinates.
    components_ : ndarray of shape (``n_components_``, d m)
        The modes of variation (orthonormal rows).
    explained_variance_ : ndarray of shape (``n_components_``,)
        Variance of the scores along each mode (ddof=1).
    explained_variance_ratio_ : ndarray of shape (``n_components_``,)
        Over the total Procrustes variance.
    n_components_, n_points_, n_features_in_ : int
        Modes kept, m, and ``d m``.

    See Also
    --------
    sklearn_gsgw.procrustes.generalized_procrustes : The superimposition.
    sklearn_gsgw.correspondence.BoneCorrespondence : Corresponded points of bone surfaces.
    sklearn_gsgw.study.map_figures.plot_shape_modes : The modes drawn on the mean bone.

    Examples
    --------
    The synthetic cohort's meshes of one bone are already in correspondence (vertex ``i``
    of every mesh lies at the same direction), so their vertices are shapes of m = 162
    points; eight right hamates:

    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_carpal_cohort
    >>> from sklearn_gsgw.shape_model import ShapeModel
    >>> cohort = make_carpal_cohort(n_female=4, n_male=4, n_vertices=162, bones=["ham"])
    >>> right = cohort[cohort.side == "R"]
    >>> shapes = np.stack([mesh.vertices for mesh in right.mesh])
    >>> shapes.shape
    (8, 162, 3)
    >>> model = ShapeModel(n_components=3).fit(shapes)
    >>> scores = model.transform(shapes)
    >>> scores.shape, model.components_.shape, model.mean_shape_.shape
    ((8, 3), (3, 486), (162, 3))
    >>> model.get_feature_names_out().tolist()
    ['shapemodel0', 'shapemodel1', 'shapemodel2']

    The shares of the Procrustes variance decrease and sum to at most 1; a float
    ``n_components`` keeps the fewest modes that reach it:

    >>> ratio = model.explained_variance_ratio_
    >>> bool(np.all(np.diff(ratio) <= 0) and ratio.sum() <= 1.0)
    True
    >>> at_90 = ShapeModel(n_components=0.9).fit(shapes)
    >>> bool(at_90.explained_variance_ratio_.sum() >= 0.9)
    True
    >>> bool(at_90.explained_variance_ratio_[:-1].sum() < 0.9)
    True

    ``inverse_transform`` of the scores gives Procrustes coordinates back: with three
    modes, what they miss of the deviations from the mean is the share of the variance
    they leave out:

    >>> aligned = model.align(shapes).reshape(len(shapes), -1)
    >>> rebuilt = model.inverse_transform(scores)
    >>> mean = model.mean_shape_.reshape(1, -1)
    >>> missed = np.sum((aligned - rebuilt) ** 2) / np.sum((aligned - mean) ** 2)
    >>> bool(np.isclose(missed, 1.0 - ratio.sum()))
    True

    With scaling the shapes are at unit centroid size; sizes are kept in mesh units
    (millimetres), and ``mode_shapes`` draws shapes along a mode at that size:

    >>> bool(np.isclose(np.sum((model.mean_shape_ - model.mean_shape_.mean(0)) ** 2), 1.0))
    True
    >>> model.centroid_size_.shape
    (8,)
    >>> print(f"mean centroid size {model.mean_centroid_size_:.0f} mm")
    mean centroid size 111 mm
    >>> model.mode_shapes(0, sd=(-2.0, 0.0, 2.0)).shape
    (3, 162, 3)
    """

    _constraints = {
        "n_components": [Interval(Integral, 1, None, closed="left"),
                         Interval(Real, 0, 1, closed="neither"), None],
        "scaling": ["boolean"],
        "n_dims": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(self, *, n_components=None, scaling=True, n_dims=3):
        self.n_components = n_components
        self.scaling = scaling
        self.n_dims = n_dims

    def _flat(self, X, *, reset: bool) -> np.ndarray:
        _refuse_meshes(X)
        if isinstance(X, np.ndarray) and X.ndim == 3 or (
                isinstance(X, list) and np.ndim(X) == 3):
            X = np.asarray(X, dtype=np.float64)
            if X.shape[2] != self.n_dims:
                raise ValueError(f"X has {X.shape[2]} coordinates per point but n_dims="
                                 f"{self.n_dims}")
            X = np.asarray(X, dtype=np.float64).reshape(len(X), -1)
        X = validate_data(self, X, reset=reset, dtype=np.float64)
        if X.shape[1] % self.n_dims:
            raise ValueError(f"X has {X.shape[1]} feature(s), not a multiple of n_dims="
                             f"{self.n_dims}: pass (n, m, d) shapes or (n, d m) rows")
        return X

    def fit(self, X, y=None):
        """Superimpose the shapes and fit the modes.

        Parameters
        ----------
        X : array-like of shape (n_samples, m, d) or (n_samples, d m)
        y : None
            Ignored.

        Returns
        -------
        self
        """
        check_params(self)
        X = self._flat(X, reset=True)
        if len(X) < 2:
            raise ValueError(f"ShapeModel needs at least 2 shapes, got n_samples={len(X)}")
        shapes = X.reshape(len(X), -1, self.n_dims)
        if shapes.shape[1] < 2:
            raise ValueError(f"X has {X.shape[1]} feature(s), one point of dimension "
                             f"{self.n_dims}: a shape needs at least two points")
        gpa = generalized_procrustes(shapes, scaling=bool(self.scaling))
        self.mean_shape_, self.aligned_ = gpa.mean, gpa.aligned
        self.centroid_size_ = gpa.centroid_size
        self.mean_centroid_size_ = float(np.mean(gpa.centroid_size))
        self.n_points_ = shapes.shape[1]
        self._fit_pca(gpa.aligned.reshape(len(X), -1) - gpa.mean.reshape(1, -1))
        return self

    def _fit_pca(self, centred: np.ndarray) -> None:
        _, s, Vt = np.linalg.svd(centred, full_matrices=False)
        variance = s**2 / (len(centred) - 1)
        total = variance.sum()
        rank = int(np.count_nonzero(s > s.max(initial=0.0) * max(centred.shape) * 1e-12))
        rank = max(rank, 1)
        if self.n_components is None:
            k = min(rank, len(centred) - 1)
        elif isinstance(self.n_components, Integral):
            k = int(self.n_components)
            if k > min(centred.shape):
                raise ValueError(f"n_components={k} exceeds min(n_samples, n_features) = "
                                 f"{min(centred.shape)}")
        else:
            ratio = np.cumsum(variance) / total if total > 0 else np.ones_like(variance)
            k = int(np.searchsorted(ratio, self.n_components) + 1)
        k = max(1, min(k, len(Vt)))
        self.components_ = Vt[:k]
        self.explained_variance_ = variance[:k]
        self.explained_variance_ratio_ = (variance[:k] / total if total > 0
                                          else np.zeros(k))
        self.n_components_ = k

    def align(self, X) -> np.ndarray:
        """Procrustes coordinates of X on the fitted mean, shape (n, m, d)."""
        check_is_fitted(self)
        X = self._flat(X, reset=False)
        return align_to(X.reshape(len(X), -1, self.n_dims), self.mean_shape_,
                        scaling=bool(self.scaling))

    def transform(self, X):
        """Scores of X on the modes: ``(align(X) - mean) @ components_.T``.

        Returns
        -------
        ndarray of shape (n_samples, ``n_components_``)
        """
        aligned = self.align(X)
        aligned = aligned.reshape(len(aligned), -1)
        return (aligned - self.mean_shape_.reshape(1, -1)) @ self.components_.T

    def inverse_transform(self, X):
        """Procrustes coordinates ``mean + scores @ components_``, shape (n, d m)."""
        check_is_fitted(self)
        scores = np.asarray(X, dtype=np.float64)
        return self.mean_shape_.reshape(1, -1) + scores @ self.components_

    def mode_shapes(self, mode: int = 0, sd=(-2.0, 0.0, 2.0)) -> np.ndarray:
        """Shapes along one mode, ``mean + s sqrt(variance) component`` for each ``s`` in
        ``sd``, in mesh units (times ``mean_centroid_size_`` with scaling).

        Returns
        -------
        ndarray of shape (len(sd), m, d)
        """
        check_is_fitted(self)
        if not 0 <= mode < self.n_components_:
            raise ValueError(f"mode must be in [0, {self.n_components_}), got {mode}")
        steps = np.asarray(sd, dtype=np.float64)[:, None]
        scores = np.zeros((len(steps), self.n_components_))
        scores[:, mode] = steps[:, 0] * np.sqrt(self.explained_variance_[mode])
        unit = self.mean_centroid_size_ if self.scaling else 1.0
        return unit * self.inverse_transform(scores).reshape(len(steps), -1, self.n_dims)

    def group_means(self, X, y):
        """Mean Procrustes shape of each group, in mesh units.

        Returns
        -------
        classes : ndarray of shape (g,)
        means : ndarray of shape (g, m, d)
        """
        aligned = self.align(X)
        classes, codes = np.unique(np.asarray(y), return_inverse=True)
        unit = self.mean_centroid_size_ if self.scaling else 1.0
        return classes, unit * np.stack([aligned[codes.ravel() == k].mean(axis=0)
                                         for k in range(len(classes))])

    def get_feature_names_out(self, input_features=None):
        """``["shapemodel0", "shapemodel1", ...]``, one per mode."""
        check_is_fitted(self)
        return np.asarray([f"shapemodel{k}" for k in range(self.n_components_)],
                          dtype=object)

    def centroid_sizes(self, X) -> np.ndarray:
        """Centroid size of each shape of X, in mesh units, shape (n,)."""
        X = self._flat(X, reset=False)
        return centroid_size(X.reshape(len(X), -1, self.n_dims))
