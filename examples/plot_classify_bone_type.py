"""
Which bone is it? Classification from spectral descriptors
==========================================================

Predict the carpal-bone type from spectral shape descriptors. The synthetic cohort
(:func:`sklearn_gsgw.datasets.make_carpal_cohort`) holds nine bone types per wrist. Each
descriptor -- the GSGW with the paper's seed weighting, the GSGW with normalized weighting
and the GPS embedding -- feeds the same scikit-learn pipeline::

    descriptor -> log -> StandardScaler -> PCA -> LinearDiscriminantAnalysis

scored by grouped cross-validation: ``GroupKFold`` by subject, so that no subject's bones
sit in both the training and the test folds (its left and right bones are near mirror
images, which a plain ``KFold`` would leak). The Laplace-Beltrami spectra are computed once
and shared by every descriptor and fold; the descriptors are fitted inside the folds.

All three descriptors are positive and size acts on them multiplicatively (the seed GSGW
scales as the squared mean vertex area), so the logarithm turns size into a shift that the
linear discriminant can separate from shape. Linear discriminant analysis pools the
within-bone covariance (mostly subject variation) over the nine classes.

The documentation build runs it on 8 subjects (144 meshes, 4 folds). Run
``python examples/plot_classify_bone_type.py --full`` for the paper-sized cohort of 20
subjects (360 meshes, 5 folds), whose accuracies are quoted in the datasets page.
"""

from __future__ import annotations

import sys
import time
import warnings

import numpy as np
from sklearn.decomposition import PCA
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.model_selection import GroupKFold, cross_val_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import FunctionTransformer, StandardScaler

from sklearn_gsgw.datasets import make_carpal_cohort
from sklearn_gsgw.descriptors import GPSEmbedding, GSGWTransformer, MixedResolutionWarning
from sklearn_gsgw.spectrum import LBOSpectrum

# %%
# The descriptors and the classifier
# ----------------------------------

N_EIGS = 31
RESOLUTION = 30


def descriptors():
    """The compared descriptors, by display name."""
    return {
        "GSGW (seed weighting)": GSGWTransformer(resolution=RESOLUTION, weighting="seed"),
        "GSGW (normalized weighting)": GSGWTransformer(resolution=RESOLUTION,
                                                       weighting="normalized"),
        "GPS": GPSEmbedding(),
    }


def classifier(descriptor, n_components=15):
    """Descriptor -> log -> StandardScaler -> PCA -> linear discriminant analysis."""
    return make_pipeline(descriptor, FunctionTransformer(np.log, feature_names_out="one-to-one"),
                         StandardScaler(), PCA(n_components=n_components),
                         LinearDiscriminantAnalysis())


# %%
# Grouped cross-validation
# ------------------------
#
# ``main`` computes the spectra once, then cross-validates each descriptor's pipeline.


def main(n_female=10, n_male=10, n_splits=5, random_state=0, n_jobs=None, verbose=True):
    """Grouped-CV accuracy of bone-type prediction for each descriptor.

    Parameters
    ----------
    n_female, n_male : int, default=10
        Cohort size (the paper's 10 + 10 subjects, 360 meshes).
    n_splits : int, default=5
        Folds of ``GroupKFold`` (by subject); at most the number of subjects.
    random_state : int, default=0
        Seed of the cohort.
    n_jobs : int or None
        Workers for the eigen-solves.
    verbose : bool, default=True
        Print the accuracies.

    Returns
    -------
    dict
        Descriptor name -> mean accuracy over the folds (a float in [0, 1]).
    """
    started = time.perf_counter()
    table = make_carpal_cohort(n_female, n_male, random_state=random_state)
    spectra = LBOSpectrum(n_eigs=N_EIGS, n_jobs=n_jobs).fit_transform(table["mesh"].tolist())
    bones, subjects = table["bone"].to_numpy(), table["subject"].to_numpy()
    cv = GroupKFold(n_splits=n_splits)
    accuracies = {}
    for name, descriptor in descriptors().items():
        scores = cross_val_score(classifier(descriptor), spectra, bones,
                                 groups=subjects, cv=cv, scoring="accuracy")
        accuracies[name] = float(np.mean(scores))
        if verbose:
            print(f"{name:<30} accuracy {np.mean(scores):.3f} "
                  f"(fold min {np.min(scores):.3f}, {n_splits}-fold GroupKFold by subject)")
    if verbose:
        print(f"{len(table)} meshes, {table['subject'].nunique()} subjects, "
              f"{len(set(bones))} bone types, {time.perf_counter() - started:.1f} s")
    return accuracies


# %%
# Results
# -------
#
# The seed GSGW warns that the mean vertex areas differ between bone types
# (:class:`~sklearn_gsgw.descriptors.MixedResolutionWarning`): that is intended here, since
# size is part of what tells the bones apart.

if __name__ == "__main__":
    SMALL = {"n_female": 4, "n_male": 4, "n_splits": 4}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MixedResolutionWarning)
        accuracies = main(**({} if "--full" in sys.argv[1:] else SMALL))

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 2.5), layout="constrained")
    ax.barh(list(accuracies), list(accuracies.values()), color=["C0", "C1", "C2"])
    ax.set_xlim(0, 1)
    ax.set_xlabel("grouped-CV accuracy (GroupKFold by subject)")
    ax.invert_yaxis()
    plt.show()
