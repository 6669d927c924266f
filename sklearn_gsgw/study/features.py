"""The study's descriptor matrices: every descriptor computed from the same spectra."""

from __future__ import annotations

import warnings

import numpy as np

from ..descriptors.gsgw import MixedResolutionWarning
from .names import DESCRIPTORS

__all__ = ["check_descriptors", "descriptor_estimator", "descriptor_matrices"]


def check_descriptors(descriptors) -> tuple[str, ...]:
    """Descriptor keys as a tuple without repeats; unknown keys raise ValueError."""
    if isinstance(descriptors, str):
        descriptors = [d.strip() for d in descriptors.split(",") if d.strip()]
    descriptors = tuple(dict.fromkeys(descriptors))
    unknown = [d for d in descriptors if d not in DESCRIPTORS]
    if not descriptors or unknown:
        raise ValueError(f"unknown descriptor(s) {unknown or descriptors!r}; "
                         f"choose from {', '.join(DESCRIPTORS)}")
    return descriptors


def descriptor_estimator(key: str, resolution: int, n_eigs: int):
    """A fresh descriptor transformer for ``key`` (all work on given spectra)."""
    from .. import descriptors as d

    if key in ("gsgw", "gsgw_unit_area"):
        return d.GSGWTransformer(resolution=resolution, n_eigs=n_eigs, weighting="seed")
    if key == "gsgw_normalized":
        return d.GSGWTransformer(resolution=resolution, n_eigs=n_eigs, weighting="normalized")
    classes = {"gps": "GPSEmbedding", "shapedna": "ShapeDNA", "cshapedna": "CShapeDNA",
               "hks": "HKS", "wks": "WKS", "sihks": "SIHKS"}
    estimator = getattr(d, classes[key])()
    if "n_eigs" in estimator.get_params():
        estimator.set_params(n_eigs=n_eigs)
    return estimator


def descriptor_matrices(spectra, descriptors, resolution, n_eigs, *, mesh_names=None):
    """Descriptor matrix and feature names for every descriptor key, from the same spectra.

    ``mesh_names`` (one per spectrum) name the meshes whose descriptor is not finite.
    """
    unit = None
    features, names = {}, {}
    for key in descriptors:
        inputs = spectra
        if key == "gsgw_unit_area":
            unit = unit if unit is not None else [s.unit_area() for s in spectra]
            inputs = unit
        estimator = descriptor_estimator(key, resolution, n_eigs)
        with warnings.catch_warnings():
            # fitted on all bones at once, the seed weighting warns that their vertex densities
            # differ; the tests compare one bone-side at a time, and a spread within one of
            # them gets a note in run_study
            warnings.simplefilter("ignore", MixedResolutionWarning)
            X = np.asarray(estimator.fit_transform(inputs), dtype=np.float64)
        bad = np.flatnonzero(~np.all(np.isfinite(X), axis=1))
        if bad.size:
            which = [mesh_names[i] if mesh_names is not None else f"row {i}" for i in bad[:10]]
            raise ValueError(f"descriptor {key!r} produced non-finite values for "
                             f"{bad.size} mesh(es): {', '.join(map(str, which))}")
        features[key] = X
        names[key] = np.asarray(estimator.get_feature_names_out(), dtype=object)
    return features, names
