"""Smoke test of the whole pipeline, for the minimum-versions check (ci/min_versions.py).

meshes -> LBOSpectrum -> GSGWTransformer -> PCA -> GroupShapeTest, a grid search with
the group-test scorers, pandas output, and a tiny population study with its report.
Exits non-zero (an exception) on any failure; prints the versions it ran with.
"""

from __future__ import annotations

import importlib.metadata
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd


def main() -> None:
    root = Path(__file__).resolve().parents[1]
    sys.path.insert(0, str(root))
    from sklearn.decomposition import PCA
    from sklearn.model_selection import GridSearchCV
    from sklearn.pipeline import Pipeline

    import sklearn_gsgw
    from sklearn_gsgw import (
        GroupShapeTest,
        GSGWTransformer,
        LBOSpectrum,
        WholeDataSplit,
        make_carpal_cohort,
        run_study,
    )
    from sklearn_gsgw.stats import group_test_scoring

    assert Path(sklearn_gsgw.__file__).resolve().is_relative_to(root), sklearn_gsgw.__file__
    table = make_carpal_cohort(n_female=3, n_male=3, n_vertices=162, bones=["cap", "lun"])
    capitates = table[(table["bone"] == "cap") & (table["side"] == "R")]
    meshes, y = capitates["mesh"].tolist(), capitates["sex"].to_numpy()

    pipe = Pipeline([("spectrum", LBOSpectrum(n_eigs=12)), ("gsgw", GSGWTransformer(resolution=4)),
                     ("pca", PCA(n_components=2)),
                     ("test", GroupShapeTest(n_permutations=50, random_state=0))])
    pipe.fit(meshes, y)
    # the pipeline's p is statsmodels' Wilks' lambda on its own PCA scores
    from statsmodels.multivariate.manova import MANOVA

    scores = pd.DataFrame(pipe[:-1].transform(meshes), columns=["pc1", "pc2"]).assign(group=y)
    wilks = MANOVA.from_formula("pc1 + pc2 ~ C(group)", scores).mv_test().results["C(group)"]
    expected = float(wilks["stat"].loc["Wilks' lambda", "Pr > F"])
    assert np.isclose(pipe[-1].pvalue_, expected, rtol=1e-9, atol=0), (pipe[-1].pvalue_, expected)
    search = GridSearchCV(pipe, {"gsgw__resolution": [3, 4]}, cv=WholeDataSplit(),
                          scoring=group_test_scoring(), refit="neg_log10_p_manova")
    search.fit(meshes, y)
    assert np.isfinite(search.best_score_), search.best_score_
    frame = Pipeline(pipe.steps[:2]).set_output(transform="pandas").fit_transform(meshes)
    assert frame.shape == (len(meshes), 14), frame.shape

    # the other operators, two joblib workers with a progress bar, a mesh file
    from sklearn_gsgw.io import load_mesh

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bone.off"
        mesh = meshes[0]
        path.write_text("OFF\n" + f"{mesh.n_vertices} {mesh.n_faces} 0\n"
                        + "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in mesh.vertices.tolist())
                        + "".join(f"3 {a} {b} {c}\n" for a, b, c in mesh.faces.tolist()))
        spectra = LBOSpectrum(n_eigs=6, mass="barycentric", laplacian="intrinsic_delaunay",
                              n_jobs=2, verbose=1, cache=False).transform([path, meshes[1]])
        assert load_mesh(path).n_vertices == mesh.n_vertices
    assert all(s.n_eigs == 6 and s.eigenvalues[1] > 0 for s in spectra)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the tiny cohort warns about its size
        result = run_study(table, n_permutations=49, resolution=5, sensitivity_resolutions=(3, 5),
                           sensitivity_n_eigs=(11, 21))
    assert set(result.sides) == {"R", "L"}, result.sides
    from sklearn_gsgw.study import write_report

    with tempfile.TemporaryDirectory() as out:
        write_report(result, out)
        assert any(Path(out).iterdir())
    versions = {name: importlib.metadata.version(name) for name in
                ("numpy", "scipy", "scikit-learn", "pandas", "statsmodels", "libigl", "joblib",
                 "threadpoolctl", "matplotlib", "pillow", "tqdm")}
    print("smoke test passed with", ", ".join(f"{k} {v}" for k, v in versions.items()))


if __name__ == "__main__":
    main()
