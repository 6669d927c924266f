"""The methods paragraph of the report: every parameter of the run, the version and the seed."""

from __future__ import annotations

import pandas as pd

from .group_tests import ALPHA, AUTO_N_COMPONENTS, IMBALANCE_RATIO
from .mesh_qc import inputs_methods
from .names import DESCRIPTORS, bone_label, side_label
from .result import StudyResult
from .tables import MIN_DEN_DF, group_sizes_text

__all__ = ["KERNEL_FORMULAS", "methods_text", "permutation_schemes"]

#: The formula of a GSGW kernel, after its name in the methods paragraph.
KERNEL_FORMULAS = {"mexican_hat": " g(x) = x exp(-x)"}


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def permutation_schemes(results: pd.DataFrame) -> str:
    """How the permutation p-values of the tested bone-sides were computed, one clause per
    scheme: exact enumeration (of how many relabelings) or Monte Carlo (how many), the
    smallest p each can give, and whether that reaches :data:`ALPHA`."""
    tested = results[results["permutation_p"].notna()].drop_duplicates(["side", "bone"])
    clauses = []
    for (exact, n), part in tested.groupby(["exact", "n_relabelings"], sort=False):
        sizes = "; ".join(dict.fromkeys(group_sizes_text(s) for s in part["group_sizes"]))
        floor = part["min_p"].max()
        reach = (f", which cannot reach {ALPHA}" if part["min_p"].min() > ALPHA else "")
        how = (f"exact enumeration of all {n:,} distinct relabelings (p = k / {n:,})" if exact
               else f"Monte Carlo with {n:,} random relabelings (p = (1 + k) / {n + 1:,})")
        clauses.append(f"{how}, smallest attainable p {floor:.3g}{reach}, for "
                       f"{_plural(len(part), 'bone-side')} (groups {sizes})")
    return "; ".join(clauses)


def _test_methods(p: dict, sizes, schemes: str) -> str:
    """The sentences of methods_text that describe the model, the tests, the effect sizes
    and the dispersion test."""
    covariates = p.get("covariate_encodings") or p.get("covariates") or []
    after = (f", the group term tested after the covariates {', '.join(covariates)}"
             if covariates else "")
    groups = (f"difference between the groups of '{p['group_column']}' (sizes per bone: "
              f"{'; '.join(group_sizes_text(s) for s in sizes)}; test "
              f"{p.get('test', 'manova')!s}, model "
              f"{p.get('formula', 'shape ~ ' + p['group_column'])!s}{after}) ")
    permutations = (f"at most {p['n_permutations']} random relabelings per test, all distinct "
                    f"relabelings enumerated when there are at most {p['n_permutations']}: "
                    f"{schemes}")
    scheme = "Freedman-Lane residual permutation" if covariates else "label-permutation test"
    dispersion = (f" Beside every group test the dispersions of the groups were tested "
                  f"(PERMDISP, DispersionTest: distances to the group spatial medians, "
                  f"permutation p) on the {{}}, one-way, with the same seed; a warning marks "
                  f"the tests whose groups differ in dispersion (p <= {ALPHA}) and in size "
                  f"(the largest at least {IMBALANCE_RATIO} times the smallest).")
    if p.get("test") == "permanova":
        return (f"For every side, bone and descriptor the descriptor matrix itself (no PCA) "
                f"was tested for a {groups}by PERMANOVA (pseudo-F of the Euclidean distances, "
                f"{scheme}) with {permutations}. Effect sizes: R^2 of the group term and "
                f"the standardized effect Z (the standard deviate of log pseudo-F among the "
                f"relabelings)." + dispersion.format("Euclidean distances of the same matrix"))
    size = (f"at most {AUTO_N_COMPONENTS} components, fewer where the MANOVA F would keep "
            f"fewer than {MIN_DEN_DF} denominator degrees of freedom (n_components = auto; "
            f"each test's size is in results.csv)" if p["n_components"] == "auto"
            else f"{p['n_components']} components")
    return (f"For every side, bone and descriptor the descriptor matrix was reduced by PCA "
            f"to {size} (whitened; capped at n - g - c and at the "
            f"numerical rank), then tested for a {groups}by "
            f"{'MANCOVA' if covariates else 'one-way MANOVA'} ({p['statistic']} statistic, "
            f"F approximation; F tests with fewer than {MIN_DEN_DF} denominator degrees of "
            f"freedom are marked) and by a {scheme} with {permutations}. Effect sizes: "
            f"partial eta squared of the F (df1 F / (df1 F + df2)) and the standardized "
            f"effect Z (the standard deviate of log F among the relabelings)."
            + dispersion.format("same whitened PCA scores"))


def methods_text(result: StudyResult) -> str:
    """A paragraph that records every parameter of the run, the version and the seed.

    Parameters
    ----------
    result : StudyResult

    Returns
    -------
    str
        Markdown text for the report's methods section.

    See Also
    --------
    write_report : The report whose methods section it is.
    StudyResult.parameters : The parameters it records.

    Examples
    --------
    >>> from sklearn_gsgw.datasets import make_carpal_cohort
    >>> from sklearn_gsgw.study import methods_text, run_study
    >>> cohort = make_carpal_cohort(n_female=3, n_male=3, n_vertices=102, bones=["ham"])
    >>> result = run_study(cohort, "sex", descriptors=("gps",), n_eigs=11,
    ...                    n_components=3, n_permutations=99, sensitivity=None)
    >>> text = methods_text(result)
    >>> text.startswith(f"Analysis with sklearn-gsgw {result.parameters['version']}. ")
    True
    >>> sentences = text.split(". ")
    >>> print(sentences[1])
    For each of the 12 meshes the first 11 eigenpairs of the Laplace-Beltrami operator
    (W phi = lambda A phi, cotan stiffness W, voronoi lumped mass A) were computed once;
    descriptors use the first 11 (including lambda_1 = 0)
    >>> print(next(s for s in sentences if s.startswith("Random seed")))
    Random seed 0 (one stream per bone-side derived from the seed, the same permutations
    for every descriptor of a bone-side)

    The permutation scheme of each group size, and whether it can reach 0.05:

    >>> print(next(s for s in sentences if "exact enumeration" in s).split(": ")[-1])
    exact enumeration of all 20 distinct relabelings (p = k / 20), smallest attainable p
    0.1, which cannot reach 0.05, for 2 bone-sides (groups F 3, M 3)
    """
    p = result.parameters
    labels = ", ".join(DESCRIPTORS.get(d, d) for d in p["descriptors"])
    sizes = result.results.drop_duplicates(["side", "bone"])["group_sizes"].unique()
    text = (
        f"Analysis with sklearn-gsgw {p['version']}. For each of the {p['n_meshes']} meshes the "
        f"first {p['n_eigs_solved']} eigenpairs of the Laplace-Beltrami operator "
        f"(W phi = lambda A phi, {p['laplacian']} stiffness W, {p['mass']} lumped mass A) "
        f"were computed "
        f"once; descriptors use the first {p['n_eigs']} (including lambda_1 = 0). "
        f"Descriptors: {labels}. GSGW: resolution R = {p['resolution']} "
        f"({(p['resolution'] + 1) * (p['resolution'] + 2) // 2 - 1} features), "
        f"{p['gsgw_kernel']} kernel{KERNEL_FORMULAS.get(str(p['gsgw_kernel']), '')}, "
        f"lambda_min = lambda_max / {p['gsgw_lpfactor']}, seed "
        f"weighting a_j^2 (the paper's); 'unit area' is the same GSGW of each spectrum "
        f"rescaled to unit surface area (lambda A, phi sqrt(A), a / A), which removes size; "
        f"'normalized weighting' uses (a_j / mean a)^2. GPS embedding: 1 / sqrt(lambda_i A), "
        f"i = 2..{p['n_eigs']}. "
        + _test_methods(p, sizes, permutation_schemes(result.results)) + f" Random seed "
        f"{p['random_state']} (one stream per bone-side derived from the seed, the same "
        f"permutations for every descriptor of a bone-side). "
        f"Corrected p-values: Holm and Benjamini-Hochberg, family = {p['correction_family']}."
    )
    text += inputs_methods(p)
    if "on_error" in p:
        text += (f" Meshes that could not be read or solved: on_error = {p['on_error']!s} "
                 f"({p.get('n_skipped', 0)!s} skipped).")
    if p.get("sensitivity"):
        side, bone = p["sensitivity"]
        text += (
            f" Sensitivity: MANOVA p of the {bone_label(bone).lower()} "
            f"({side_label(side).lower()}; {p.get('sensitivity_choice') or 'given'}) over R in "
            f"{p['sensitivity_resolutions']} "
            f"and number of eigenvalues in {p['sensitivity_n_eigs']}, by GridSearchCV "
            f"(GSGWTransformer -> RankCappedPCA -> GroupShapeTest, whole-cohort split) on the "
            f"same spectra."
        )
    return text
