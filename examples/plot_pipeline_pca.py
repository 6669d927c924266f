"""
A scikit-learn pipeline: meshes to GSGW to PCA
==============================================

The descriptors are scikit-learn transformers, so a whole analysis is one
:class:`~sklearn.pipeline.Pipeline`::

    meshes -> LBOSpectrum -> GSGWTransformer -> log -> StandardScaler -> PCA

Here it maps three bone types of a small synthetic cohort
(:func:`~sklearn_gsgw.datasets.make_carpal_cohort`) to the plane of the first two
principal components.
"""

# %%
# A small cohort
# --------------
#
# One row per mesh: ``subject``, ``side``, ``bone``, ``sex``, ``age`` and the mesh itself
# (a :class:`~sklearn_gsgw.mesh.TriMesh` of 1,502 vertices, in millimetres).

import matplotlib.pyplot as plt
import numpy as np
from sklearn.decomposition import PCA
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import FunctionTransformer, StandardScaler

from sklearn_gsgw.datasets import make_carpal_cohort
from sklearn_gsgw.descriptors import GSGWTransformer
from sklearn_gsgw.spectrum import LBOSpectrum

table = make_carpal_cohort(n_female=3, n_male=3, bones=["cap", "lun", "sca"])
print(table[["subject", "side", "bone", "sex"]].head())
print(f"{len(table)} meshes")

# %%
# The pipeline
# ------------
#
# ``LBOSpectrum`` solves :math:`W\varphi = \lambda A\varphi` for the first 31 eigenpairs of
# each mesh; ``GSGWTransformer`` turns each spectrum into the :math:`p = 495` GSGW sums of
# resolution :math:`R = 30`. The bones differ in size, and so do their mean vertex areas
# at a fixed vertex count: the paper's seed weighting would let that leak into the
# descriptor (it scales as the squared mean vertex area and warns with a
# :class:`~sklearn_gsgw.descriptors.MixedResolutionWarning`), so this example uses the
# scale-invariant ``weighting="normalized"``. The GSGW is positive, its logarithm makes
# ratios into differences, and ``StandardScaler`` gives every feature the same weight
# before the PCA.

pipe = make_pipeline(
    LBOSpectrum(n_eigs=31),
    GSGWTransformer(resolution=30, weighting="normalized"),
    FunctionTransformer(np.log, feature_names_out="one-to-one"),
    StandardScaler(),
    PCA(n_components=2),
)
scores = pipe.fit_transform(table["mesh"].tolist())
pca = pipe[-1]
print("GSGW features:", pipe[1].n_features_out_)
print("explained variance ratio:", np.round(pca.explained_variance_ratio_, 3))

# %%
# The bones in the PCA plane
# --------------------------
#
# Each point is one mesh (filled: male, open: female); the bone types form separate
# clusters.

fig, ax = plt.subplots(figsize=(6, 4.5), layout="constrained")
for bone, colour in zip(["cap", "lun", "sca"], ["C0", "C1", "C2"], strict=True):
    for sex, face in (("M", colour), ("F", "none")):
        rows = ((table["bone"] == bone) & (table["sex"] == sex)).to_numpy()
        ax.scatter(scores[rows, 0], scores[rows, 1], s=40, edgecolors=colour,
                   facecolors=face, label=f"{bone}, {sex}")
ax.set_xlabel(f"PC 1 ({pca.explained_variance_ratio_[0]:.0%} of the variance)")
ax.set_ylabel(f"PC 2 ({pca.explained_variance_ratio_[1]:.0%})")
ax.set_title("log normalized GSGW (R = 30, 31 eigenpairs), PCA")
ax.legend(ncols=3, fontsize="small")
plt.show()

# %%
# The fitted pipeline is an ordinary scikit-learn estimator: ``pipe.transform`` maps new
# meshes to the same plane, ``pipe.set_params(gsgwtransformer__resolution=10)`` changes
# a parameter, and ``sklearn.base.clone(pipe)`` or :mod:`pickle` copy it.
