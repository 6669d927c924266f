"""Spectral shape descriptors on a shared scikit-learn base.

Every descriptor takes a list of :class:`~sklearn_gsgw.spectrum.Spectrum` objects (or
of meshes, turned into spectra by its ``spectrum`` estimator) and returns an
``(n_shapes, p)`` array:

- :class:`GSGWTransformer` -- the global spectral graph wavelet descriptor (Masoumi & Hamza),
- :class:`GPSEmbedding` -- area-normalized GPS coordinates (Chaudhari et al. 2014),
- :class:`ShapeDNA`, :class:`CShapeDNA` -- normalized eigenvalues and their compact DFT form,
- :class:`HKS`, :class:`WKS`, :class:`SIHKS` -- area-weighted means of heat/wave signatures.

The wavelet kernels and the filter-bank helpers live in :mod:`.kernels`.
"""

from . import kernels
from ._base import SpectralDescriptor
from .gps import GPSEmbedding
from .gsgw import RESOLUTION_WARNING_FACTOR, GSGWTransformer, MixedResolutionWarning
from .heat import HKS, SIHKS, SIHKSRangeWarning
from .shapedna import CShapeDNA, ShapeDNA
from .wave import WKS

__all__ = [
    "CShapeDNA",
    "GPSEmbedding",
    "GSGWTransformer",
    "HKS",
    "MixedResolutionWarning",
    "RESOLUTION_WARNING_FACTOR",
    "SIHKS",
    "SIHKSRangeWarning",
    "ShapeDNA",
    "SpectralDescriptor",
    "WKS",
    "kernels",
]
