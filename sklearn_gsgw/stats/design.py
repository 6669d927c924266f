"""The linear design of a group test: group codes, covariates, and the two model bases.

A group test compares the *reduced* model ``shape ~ covariates`` (design ``X_0 = [1, C]``)
with the *full* model ``shape ~ covariates + group`` (``X_1 = [1, C, D]``, ``D`` the
treatment dummies of groups 1..g-1). Everything downstream needs only two orthonormal bases:
``Q_0`` of ``col(X_0)`` and ``Q_g`` of ``col((I - H_0) D)``, the part of the group dummies
that the covariates do not explain (``H_0 = Q_0 Q_0^T``), so that the hat matrix of the group
term after the covariates is ``H_1 - H_0 = Q_g Q_g^T``.

Covariates: numeric columns enter as they are; categorical columns (pandas ``category``,
``object``, ``string`` or ``bool``) are one-hot encoded with the first (sorted) level dropped
as the reference, the treatment coding of ``C(column)`` in a formula.

Text labels (groups and categorical covariate levels) are normalized before they are
compared (:func:`normalize_labels`), so that spellings a reader cannot tell apart never
make two groups.
"""

from __future__ import annotations

import unicodedata
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
import pandas as pd

# Columns of a design whose singular values fall below this (relative to the largest, times
# max(n, k)) count as linearly dependent, as in numpy.linalg.matrix_rank.
_RANK_EPS = np.finfo(np.float64).eps

# A numeric covariate whose values differ by at most this many float64 rounding steps (ulps
# at its largest magnitude) is constant up to rounding.
ROUNDING_STEPS = 16

WHOLE_DATA_HINT = ("under cross-validation, score the test on the whole cohort with "
                   "cv=WholeDataSplit()")


def normalize_label(label):
    """A text label as it is compared: Unicode NFKC, format characters removed, stripped.

    NFKC folds compatibility forms (a fullwidth ``"\uff26"`` is ``"F"``, a no-break space
    is a space); the format characters (Unicode category Cf: zero-width space and joiners,
    word joiner, byte-order mark, direction marks, soft hyphen) are invisible and are
    removed; white space around the label is stripped. Labels that are not ``str`` (numbers,
    booleans) are returned unchanged.
    """
    if not isinstance(label, str):
        return label
    text = unicodedata.normalize("NFKC", label)
    return "".join(c for c in text if unicodedata.category(c) != "Cf").strip()


def _rows_of(flat: np.ndarray, value) -> list:
    return [i for i, v in enumerate(flat) if isinstance(v, str) and v == value][:5]


def normalize_labels(labels, *, name: str = "y") -> np.ndarray:
    """Normalized labels (:func:`normalize_label`), refusing spellings that would merge.

    Contract: every ``str`` label is replaced by its normalized form, so a label that
    differs from its normalized form but has no other spelling in ``labels`` (``"F "``
    written that way on every row, a fullwidth ``"\uff26"``) is accepted as the
    normalized label (``"F"``). Two distinct spellings with the same normalized form
    (``"F"`` and ``"F\u200b"``, or ``"F"`` and ``"F "``) are a ``ValueError`` that shows both
    (``repr``) with their rows: such labels are one group to a reader and two to a
    computer, and which one the data mean cannot be guessed. A label that is empty after
    normalization is a ``ValueError`` too. Other values pass unchanged.

    Parameters
    ----------
    labels : array-like of shape (n_samples,)
    name : str, default="y"
        What the labels are, for the messages (e.g. ``"covariate 'site'"``).

    Returns
    -------
    ndarray of shape (n_samples,)
        A string array for string input (its width may change), else an object array (or
        ``labels`` as an array when no label is text).

    See Also
    --------
    GroupShapeTest : Normalizes its group labels with this function.
    DispersionTest : Likewise.

    Examples
    --------
    One spelling per label, even with white space or a compatibility form, is accepted:

    >>> from sklearn_gsgw.stats import normalize_labels
    >>> normalize_labels(["F ", "M", "F "])
    array(['F', 'M', 'F'], dtype='<U1')
    >>> normalize_labels(["\uff26", "M"])
    array(['F', 'M'], dtype='<U1')
    >>> normalize_labels([1, 2, 1])
    array([1, 2, 1])

    Two spellings of one label (here with a zero-width space) are refused:

    >>> normalize_labels(["F", "F\u200b", "M"])
    Traceback (most recent call last):
    ...
    ValueError: y spells one label in 2 ways that differ only in invisible characters,
    Unicode compatibility forms or surrounding white space: 'F' (rows [0]) and
    'F\u200b' (rows [1]) are all 'F' once normalized (NFKC, format characters removed,
    stripped), so they would be counted as different groups; write them the same way in
    the data
    """
    array = np.asarray(labels)
    flat = array.ravel()
    if array.dtype.kind != "U" and not any(isinstance(v, str) for v in flat):
        return array
    normalized = [normalize_label(v) for v in flat]
    spellings: dict = {}
    for raw, clean in zip(flat, normalized, strict=True):
        if isinstance(raw, str):
            spellings.setdefault(clean, set()).add(str(raw))
    empty = spellings.get("", set())
    if empty:
        rows = [i for i, v in enumerate(normalized) if v == ""][:10]
        raise ValueError(f"{name} has label(s) {sorted(empty)!r} that are empty once invisible "
                         f"characters and surrounding white space are removed (rows {rows}); "
                         f"give those samples a label or drop them")
    for clean, raws in spellings.items():
        if len(raws) > 1:
            shown = [f"{raw!r} (rows {_rows_of(flat, raw)})" for raw in sorted(raws)]
            shown = ", ".join(shown[:-1]) + " and " + shown[-1]
            raise ValueError(
                f"{name} spells one label in {len(raws)} ways that differ only in invisible "
                f"characters, Unicode compatibility forms or surrounding white space: "
                f"{shown} are all {clean!r} once normalized (NFKC, format characters "
                f"removed, stripped), so they would be counted as different groups; write "
                f"them the same way in the data")
    if array.dtype.kind == "U":
        return np.array(normalized, dtype=str).reshape(array.shape)
    out = np.empty(len(flat), dtype=object)
    out[:] = normalized
    return out.reshape(array.shape)


def encode_groups(y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sorted classes, integer codes (n,) and group counts of the labels ``y``.

    Raises a ``ValueError`` naming the types when the labels cannot be sorted (e.g. a mix
    of strings and integers in an object array).
    """
    values = np.asarray(y)
    try:
        classes, codes, counts = np.unique(values, return_inverse=True, return_counts=True)
    except TypeError as exc:
        types = sorted({type(label).__name__ for label in values.ravel()})
        raise ValueError(f"the group labels y mix types that cannot be sorted ({types}); "
                         f"convert them to one type, e.g. y.astype(str)") from exc
    return classes, codes.ravel(), counts


def check_labels(y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`encode_groups` of the :func:`normalize_labels` of ``y``, after checking for
    missing labels (NaN, None, ``pd.NA``), which are a ``ValueError`` that names their
    rows."""
    missing = np.flatnonzero(pd.isna(pd.Series(np.asarray(y, dtype=object).ravel(),
                                               dtype=object)).to_numpy())
    if len(missing):
        raise ValueError(f"y contains missing group labels (NaN/None) at rows "
                         f"{missing[:10].tolist()}; drop those samples first")
    return encode_groups(normalize_labels(y, name="y (the group labels)"))


def check_groups(y, *, cv_hint: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`check_labels`, then at least two groups of at least two members each; the
    messages end with :data:`WHOLE_DATA_HINT` for the tests that are scored under
    cross-validation (``cv_hint``)."""
    classes, codes, counts = check_labels(y)
    hint = f" ({WHOLE_DATA_HINT})" if cv_hint else ""
    if len(classes) < 2:
        raise ValueError(f"a group test needs at least two groups; y has only "
                         f"{len(classes)}: {classes.tolist()}{hint}")
    singletons = classes[counts < 2]
    if len(singletons):
        raise ValueError(f"every group needs at least two members; group(s) "
                         f"{singletons.tolist()} have only one{hint}")
    return classes, codes, counts


def _meaningful_index(data):
    """The index of a pandas object unless it is the default ``RangeIndex(0, n)``."""
    if not isinstance(data, (pd.DataFrame, pd.Series)):
        return None
    index = data.index
    if isinstance(index, pd.RangeIndex) and index.start == 0 and index.step == 1:
        return None
    return index


def check_same_index(**data) -> None:
    """Raise when pandas inputs carry different row indexes (rows are matched by position).

    ``data`` maps names (``X``, ``y``, ``covariates``) to the caller's inputs. Inputs that are
    not pandas objects, or have the default ``RangeIndex(0, n)``, carry no row labels and
    are skipped; any two of the others must have equal indexes (same labels, same order),
    otherwise their rows would be paired by position with another sample's.
    """
    labelled = [(name, index) for name, value in data.items()
                if (index := _meaningful_index(value)) is not None]
    for (first, left), (second, right) in pairwise(labelled):
        if len(left) != len(right) or left.equals(right):
            continue  # a length mismatch is reported by the shape checks
        differ = np.flatnonzero(left.to_numpy() != right.to_numpy())
        if not len(differ):
            continue
        row = int(differ[0])
        mine, theirs = left.tolist()[row], right.tolist()[row]
        raise ValueError(
            f"{first} and {second} have different row indexes (position {row}: {first} has "
            f"{mine!r}, {second} has {theirs!r}); rows are matched by position, so "
            f"they would pair one sample's {second} with another's {first}. Align them first, "
            f"e.g. {second}.loc[{first}.index], or drop the labels with .reset_index(drop=True)")


@dataclass(frozen=True)
class Covariates:
    """Encoded covariates: ``matrix`` (n, c) float64, the original ``names`` (one per input
    column) and the encoded ``columns`` (one per matrix column, e.g. ``"site[T.B]"``)."""

    matrix: np.ndarray
    names: list
    columns: list

    @property
    def n_columns(self) -> int:
        return self.matrix.shape[1]


def _is_categorical(column: pd.Series) -> bool:
    return (isinstance(column.dtype, pd.CategoricalDtype) or pd.api.types.is_bool_dtype(column)
            or pd.api.types.is_object_dtype(column) or pd.api.types.is_string_dtype(column))


def covariate_encodings(frame: pd.DataFrame) -> list[str]:
    """How :func:`encode_covariates` reads each column of ``frame``, for a report:
    ``"age numeric"`` or ``"site categorical with 3 levels"``."""
    return [f"{name} categorical with {frame[name].nunique()} levels"
            if _is_categorical(frame[name]) else f"{name} numeric" for name in frame.columns]


def _as_frame(covariates, n_samples: int) -> pd.DataFrame:
    if isinstance(covariates, pd.Series):
        covariates = covariates.to_frame()
    if isinstance(covariates, pd.DataFrame):
        frame = covariates.reset_index(drop=True)
        frame.columns = [str(c) for c in frame.columns]
    else:
        values = np.asarray(covariates)
        if values.ndim == 1:
            values = values[:, None]
        if values.ndim != 2:
            raise ValueError(f"covariates must be 2-D (n_samples, n_covariates); got an array "
                             f"of shape {values.shape}")
        frame = pd.DataFrame(values, columns=[f"covariate{j}" for j in range(values.shape[1])])
        frame = frame.infer_objects()
    if len(frame) != n_samples:
        raise ValueError(f"covariates have {len(frame)} rows but X has {n_samples} samples")
    if frame.shape[1] == 0:
        raise ValueError("covariates have no columns; pass covariates=None for none")
    return frame


def _encode_column(name: str, column: pd.Series) -> tuple[np.ndarray, list]:
    missing = np.flatnonzero(pd.isna(column).to_numpy())
    if len(missing):
        raise ValueError(f"covariate {name!r} has missing values (NaN/None) at rows "
                         f"{missing[:10].tolist()}; drop or impute those samples first")
    if _is_categorical(column):
        values = normalize_labels(column.astype(object).to_numpy(), name=f"covariate {name!r}")
        levels = sorted(pd.unique(pd.Series(values, dtype=object)), key=str)
        if len(levels) < 2:
            raise ValueError(f"covariate {name!r} is constant (one level {levels[0]!r}): it "
                             f"carries no information; drop it")
        dummies = np.column_stack([values == level for level in levels[1:]]).astype(np.float64)
        return dummies, [f"{name}[T.{level}]" for level in levels[1:]]
    try:
        values = column.to_numpy(dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"covariate {name!r} is neither numeric nor categorical: {exc}") from exc
    _check_numeric(name, values)
    return values[:, None], [name]


def _check_numeric(name: str, values: np.ndarray) -> None:
    missing = np.flatnonzero(np.isnan(values))
    if len(missing):
        raise ValueError(f"covariate {name!r} has missing values (NaN/None) at rows "
                         f"{missing[:10].tolist()}; drop or impute those samples first")
    if not np.all(np.isfinite(values)):
        raise ValueError(f"covariate {name!r} has infinite values at rows "
                         f"{np.flatnonzero(~np.isfinite(values))[:10].tolist()}")
    spread, magnitude = float(np.ptp(values)), float(np.abs(values).max())
    if spread == 0:
        raise ValueError(f"covariate {name!r} is constant ({values[0]:g}): it is collinear "
                         f"with the intercept; drop it")
    if spread <= ROUNDING_STEPS * float(np.spacing(magnitude)):
        raise ValueError(
            f"covariate {name!r} is constant up to rounding: its values differ by at most "
            f"{spread:.3g}, {spread / float(np.spacing(magnitude)):.0f} float64 rounding "
            f"steps at its magnitude {magnitude:.3g}, which is no information; drop it (or, "
            f"if the variation is real, subtract the offset before converting it to float)")


def encode_covariates(covariates, n_samples: int) -> Covariates:
    """Check and encode covariates (array-like or DataFrame of shape (n, c), or None).

    Raises a ``ValueError`` for a wrong number of rows, missing or infinite values, a
    constant column, or a non-numeric column that is not categorical.
    """
    if covariates is None:
        return Covariates(np.empty((n_samples, 0)), [], [])
    if not isinstance(covariates, (pd.DataFrame, pd.Series)):
        values = np.asarray(covariates)
        if values.dtype.kind in "fiu" and values.ndim in (1, 2):  # numeric: no pandas needed
            values = values.reshape(len(values), -1).astype(np.float64)
            names = [f"covariate{j}" for j in range(values.shape[1])]
            if len(values) != n_samples:
                raise ValueError(f"covariates have {len(values)} rows but X has {n_samples} "
                                 f"samples")
            if values.shape[1] == 0:
                raise ValueError("covariates have no columns; pass covariates=None for none")
            for j, name in enumerate(names):
                _check_numeric(name, values[:, j])
            return Covariates(values, names, names)
    frame = _as_frame(covariates, n_samples)
    blocks, columns = [], []
    for name in frame.columns:
        block, names = _encode_column(name, frame[name])
        blocks.append(block)
        columns.extend(names)
    return Covariates(np.column_stack(blocks), list(frame.columns), columns)


def _orthonormal_basis(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal basis of col(A) (thin SVD) and the singular values."""
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    tol = s.max(initial=0.0) * max(A.shape) * _RANK_EPS
    return U[:, s > tol], s


def _unit_columns(A: np.ndarray) -> np.ndarray:
    """Columns scaled to unit norm (scaled to a largest entry of 1 first: no overflow)."""
    largest = np.abs(A).max(axis=0, initial=0.0)
    A = A / np.where(largest > 0, largest, 1.0)
    norms = np.linalg.norm(A, axis=0)
    return A / np.where(norms > 0, norms, 1.0)


def group_dummies(codes: np.ndarray, n_groups: int) -> np.ndarray:
    """Treatment dummies (n, g - 1) of groups 1..g-1 (group 0 is the reference)."""
    return (codes[:, None] == np.arange(1, n_groups)[None, :]).astype(np.float64)


@dataclass(frozen=True)
class Design:
    """Orthonormal bases of the reduced model (``reduced``, (n, k_0): the constant
    ``1/sqrt(n)`` first, then the centred covariates' basis) and of the group term after it
    (``group``, (n, g - 1)); ``df_resid = n - k_0 - (g - 1)``."""

    reduced: np.ndarray
    group: np.ndarray

    @property
    def df_resid(self) -> int:
        return self.reduced.shape[0] - self.reduced.shape[1] - self.group.shape[1]


def build_design(codes: np.ndarray, n_groups: int, covariates: Covariates, *,
                 strict: bool = True) -> Design:
    """The bases ``Q_0`` of ``[1, C]`` and ``Q_g`` of ``(I - H_0) D``.

    With ``strict`` (the omnibus test) linearly dependent covariates, covariates collinear
    with the group and ``n - (covariates + groups) < 1`` are ``ValueError``; without it (the
    pairwise subsets) dependent covariate columns just add nothing to the reduced model.
    Columns are scaled to unit norm before the rank checks, so they are scale-invariant.
    """
    n = len(codes)
    intercept = np.full((n, 1), 1.0 / np.sqrt(n))
    largest = np.abs(covariates.matrix).max(axis=0, initial=0.0)
    powers = 2.0 ** np.floor(np.log2(np.where(largest > 0, largest, 1.0)))
    scaled = covariates.matrix / powers  # exact: no overflow below, no digit lost
    centered = scaled - scaled.mean(axis=0)
    Qc, _ = _orthonormal_basis(_unit_columns(centered)) if centered.shape[1] else (centered, 0)
    if strict and Qc.shape[1] < centered.shape[1]:
        raise ValueError(f"the covariates {covariates.columns} are linearly dependent (with "
                         f"each other or the intercept: rank {Qc.shape[1] + 1} of "
                         f"{centered.shape[1] + 1} columns with the intercept); drop the "
                         f"redundant ones")
    Q0 = np.column_stack([intercept, Qc])
    dummies = group_dummies(codes, n_groups)
    residual = dummies - Q0 @ (Q0.T @ dummies)
    scale = np.linalg.norm(dummies, axis=0)
    Qg, sg = _orthonormal_basis(residual / scale)
    if Qg.shape[1] < n_groups - 1 or (sg.min(initial=1.0) < 1e-8):
        raise ValueError(f"the covariates {covariates.columns} are collinear with the group: "
                         f"after them the group term has (almost) no variation left (smallest "
                         f"relative singular value {sg.min(initial=0.0):.1e}), so the group "
                         f"effect cannot be separated from theirs")
    design = Design(Q0, Qg)
    if design.df_resid < 1:
        raise ValueError(
            f"too few samples for the model: n - (covariates + groups) = {n} - "
            f"({Q0.shape[1] - 1} + {n_groups}) = {design.df_resid} < 1 residual degree of "
            f"freedom; use fewer covariates or more samples")
    return design


def model_formula(covariate_names, group: str = "group") -> str:
    """``"shape ~ age + height + group"`` (the group term, named ``group``, is tested after
    the covariates)."""
    return "shape ~ " + " + ".join([*map(str, covariate_names), str(group)])
