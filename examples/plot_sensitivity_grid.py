"""
Sensitivity of the group test to the resolution and the eigenvalue count
========================================================================

How much does the sex difference of one bone depend on the GSGW's resolution :math:`R`
and on the number of eigenpairs it uses? The paper answers with a heat map of MANOVA
p-values (its Fig. 10, for the hamate). In scikit-learn terms that is a grid search whose
*score* is the group test:

- :class:`~sklearn_gsgw.stats.GroupShapeTest` ends the pipeline, and its score is
  :math:`-\\log_{10} p`;
- :class:`~sklearn_gsgw.stats.WholeDataSplit` makes the "cross-validation" one split with
  train = test = the whole cohort (a population study asks about *this* cohort, not about
  generalization);
- :func:`~sklearn_gsgw.stats.group_test_scoring` scores both p-values, MANOVA and
  permutation, for every setting.
"""

# %%
# Spectra once, truncated per grid point
# --------------------------------------
#
# The right hamates of 6 women and 6 men. The spectra are solved once with the largest
# eigenpair count of the grid; ``GSGWTransformer(n_eigs=k)`` truncates them, so the grid
# costs no further eigen-solve.

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import Pipeline

from sklearn_gsgw.datasets import make_carpal_cohort
from sklearn_gsgw.descriptors import GSGWTransformer
from sklearn_gsgw.spectrum import LBOSpectrum
from sklearn_gsgw.stats import GroupShapeTest, RankCappedPCA, WholeDataSplit, group_test_scoring
from sklearn_gsgw.study import sensitivity_grid

table = make_carpal_cohort(n_female=6, n_male=6, bones=["ham"])
table = table[table["side"] == "R"].reset_index(drop=True)
sex = table["sex"].to_numpy()
spectra = LBOSpectrum(n_eigs=31).fit_transform(table["mesh"].tolist())
print(f"{len(spectra)} right hamates, {spectra[0].n_eigs} eigenpairs each")

# %%
# The grid search
# ---------------
#
# With :math:`n = 12` shapes in :math:`g = 2` groups the MANOVA needs at most
# :math:`n - g = 10` components; five leave Wilks' F enough residual degrees of freedom.
# :class:`~sklearn_gsgw.stats.RankCappedPCA` also drops components beyond the numerical
# rank of the GSGW matrix (at :math:`R = 5` its 20 features span only 8 dimensions) and
# whitens the scores.

pipe = Pipeline([
    ("gsgw", GSGWTransformer()),
    ("pca", RankCappedPCA(n_components=5)),
    ("test", GroupShapeTest(statistic="wilks", n_permutations=199, random_state=0)),
])
grid = {"gsgw__resolution": [5, 10, 20, 30], "gsgw__n_eigs": [11, 21, 31]}
search = GridSearchCV(pipe, grid, cv=WholeDataSplit(), scoring=group_test_scoring(),
                      refit="neg_log10_p_manova").fit(spectra, sex)

results = pd.DataFrame({
    "R": search.cv_results_["param_gsgw__resolution"].astype(int),
    "n_eigs": search.cv_results_["param_gsgw__n_eigs"].astype(int),
    "MANOVA p": 10.0 ** -search.cv_results_["mean_test_neg_log10_p_manova"],
    "permutation p": 10.0 ** -search.cv_results_["mean_test_neg_log10_p_permutation"],
})
print(results.round(4).to_string(index=False))
print("strongest difference at", search.best_params_)

# %%
# The heat map
# ------------
#
# :math:`-\log_{10} p` of the MANOVA over the grid (larger: stronger difference). The
# permutation p-values are floored at :math:`1/(B + 1) = 0.005`; the tie-break of
# :func:`~sklearn_gsgw.stats.group_test_scoring` orders the settings at that floor by
# their MANOVA p.

manova = results.pivot(index="R", columns="n_eigs", values="MANOVA p")
fig, ax = plt.subplots(figsize=(5, 4), layout="constrained")
image = ax.imshow(-np.log10(manova.to_numpy()), origin="lower", cmap="viridis")
ax.set_xticks(range(manova.shape[1]), manova.columns)
ax.set_yticks(range(manova.shape[0]), manova.index)
ax.set_xlabel("number of eigenpairs")
ax.set_ylabel("resolution R")
ax.set_title("right hamate, sex: MANOVA $-\\log_{10} p$")
fig.colorbar(image, ax=ax)
plt.show()

# %%
# The same grid in one call
# -------------------------
#
# :func:`sklearn_gsgw.study.sensitivity_grid` is the study's version of this search
# (MANOVA p only); with the same PCA size it gives the same table.

table_p, _, n_components = sensitivity_grid(spectra, sex, resolutions=[5, 10, 20, 30],
                                            n_eigs=[11, 21, 31], n_components=5)
print(table_p.round(4))
print("largest difference to the search above:",
      float(np.max(np.abs(table_p.to_numpy() - manova.to_numpy()))))

# %%
# A caveat: the best setting of such a search is selected *on the data it is tested on*,
# so its p-value is biased downward by the selection. Report the whole grid, or confirm
# the chosen setting on new data.
