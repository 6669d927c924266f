"""Global heat kernel signatures: HKS (Sun, Ovsjanikov & Guibas 2009) and SIHKS
(Bronstein & Kokkinos 2010).

Both start from the per-vertex heat kernel signature
``HKS(j, t) = sum_l exp(-lambda_l t) phi_l(j)**2`` over all ``k`` eigenpairs (the
constant one, ``lambda_1 = 0``, included) and average over the surface with the
vertex areas: ``mean_j = sum_j a_j (.) / A``. The time grid is learned once in
``fit`` from the training population and shared by every shape.
"""

from __future__ import annotations

from numbers import Integral, Real

import numpy as np

from .._params import Interval
from ._base import (
    SpectralDescriptor,
    fixed_grid,
    population_eigenvalue_range,
    shape_name,
)

__all__ = ["HKS", "SIHKS"]

_LN10 = float(np.log(10.0))
_CHUNK = 4096  # vertices per block in SIHKS (bounds memory at ~4096 x n_taus floats)


class HKS(SpectralDescriptor):
    """Area-weighted mean heat kernel signature on a population-wide time grid.

    ``HKS_t = sum_j a_j HKS(j, t) / A = sum_l exp(-lambda_l t) c'_l`` with
    ``c'_l = sum_j a_j phi_l(j)**2 / A`` (``= 1/A`` for A-orthonormal eigenvectors,
    so the global HKS is the heat trace divided by the area).

    Parameters
    ----------
    n_times : int, default=100
        Number of log-spaced times when ``times`` is None.
    times : array-like of shape (n_times,) or None, default=None
        Fixed time grid. ``None``: learned in ``fit`` as ``n_times`` log-spaced times
        in ``[4 ln10 / lambda_max, 4 ln10 / lambda_2]`` (Sun et al.'s range), with
        ``lambda_2`` and ``lambda_max = lambda_k`` the medians over the training spectra.
    n_eigs : int or None, default=None
    spectrum : LBOSpectrum or None, default=None

    Attributes
    ----------
    times_ : ndarray of shape (n_times,)
    n_eigs_, n_features_out_, spectrum_
    """

    _constraints: dict = {
        **SpectralDescriptor._constraints,
        "n_times": [Interval(Integral, 1, None, closed="left")],
        "times": ["array-like", None],
    }
    _min_eigs = 2

    def __init__(self, *, n_times=100, times=None, n_eigs=None, spectrum=None):
        self.n_times = n_times
        self.times = times
        self.n_eigs = n_eigs
        self.spectrum = spectrum

    def _fit_spectra(self, spectra):
        if self.times is not None:
            times = fixed_grid(self.times, "times")
            if np.any(times <= 0):
                raise ValueError("times must be positive")
            self.times_ = times
            return
        lambda_2, lambda_max = population_eigenvalue_range(spectra, "HKS")
        self.times_ = np.geomspace(4 * _LN10 / lambda_max, 4 * _LN10 / lambda_2, self.n_times)

    def _feature_names(self):
        return [f"hks_t{i}" for i in range(1, self.times_.shape[0] + 1)]

    def _describe(self, spectra):
        return np.vstack([
            np.exp(-np.outer(self.times_, s.eigenvalues)) @ (s.area_moments / s.total_area)
            for s in spectra
        ])


class SIHKS(SpectralDescriptor):
    """Area-weighted mean scale-invariant HKS (Bronstein & Kokkinos 2010).

    Per vertex: sample ``h(tau) = HKS(j, alpha**tau)`` on a uniform ``tau`` grid, take
    the log (a uniform scaling by ``s`` multiplies ``h`` by ``s**-2`` and shifts ``tau``
    by ``2 log_alpha s``), difference it, ``d(tau) = log h(tau + dtau) - log h(tau)``
    (removes the factor), and keep the moduli of the discrete Fourier transform
    ``|D_f|`` at the ``n_frequencies`` lowest frequencies ``f = 0, 1, ...`` (removes
    the shift). The descriptor is ``sum_j a_j |D_f|(j) / A``.

    Parameters
    ----------
    alpha : float, default=2.0
        Base of the log-sampled times ``t = alpha**tau``.
    tau_step : float, default=1/16
        Spacing of the ``tau`` grid (Bronstein & Kokkinos use 1/16).
    taus : array-like or None, default=None
        Fixed uniform ``tau`` grid (e.g. ``numpy.arange(1, 25 + 1/32, 1/16)``, the
        paper's). ``None``: learned in ``fit`` from ``log_alpha(1e-4 / lambda_max)`` to
        ``log_alpha(100 / lambda_2)`` in steps of ``tau_step`` (medians over the training
        spectra), so that ``d`` has decayed to ~0 at both ends and the DFT modulus is
        nearly shift invariant.
    n_frequencies : int, default=6
        Number of low frequencies kept.
    n_eigs : int or None, default=None
    spectrum : LBOSpectrum or None, default=None

    Attributes
    ----------
    taus_ : ndarray of shape (n_taus,)
    n_eigs_, n_features_out_, spectrum_

    Notes
    -----
    Unlike the other global descriptors, SIHKS has no ``O(k)`` summary per shape
    (the log acts per vertex, on a grid learned from the population), so a batch
    of meshes holds all its spectra until ``transform`` returns.
    """

    _constraints: dict = {
        **SpectralDescriptor._constraints,
        "alpha": [Interval(Real, 1, None, closed="neither")],
        "tau_step": [Interval(Real, 0, None, closed="neither")],
        "taus": ["array-like", None],
        "n_frequencies": [Interval(Integral, 1, None, closed="left")],
    }
    _min_eigs = 2

    def __init__(self, *, alpha=2.0, tau_step=1 / 16, taus=None, n_frequencies=6, n_eigs=None,
                 spectrum=None):
        self.alpha = alpha
        self.tau_step = tau_step
        self.taus = taus
        self.n_frequencies = n_frequencies
        self.n_eigs = n_eigs
        self.spectrum = spectrum

    def _fit_spectra(self, spectra):
        if self.taus is not None:
            taus = fixed_grid(self.taus, "taus")
            steps = np.diff(taus)
            if steps.size and not (np.all(steps > 0) and np.allclose(steps, steps[0], rtol=1e-6)):
                raise ValueError("taus must be increasing and uniformly spaced (the DFT needs it)")
        else:
            lambda_2, lambda_max = population_eigenvalue_range(spectra, "SIHKS")
            log_alpha = np.log(self.alpha)
            start = np.log(1e-4 / lambda_max) / log_alpha
            stop = np.log(100.0 / lambda_2) / log_alpha
            n_steps = int(np.ceil((stop - start) / self.tau_step))
            taus = start + self.tau_step * np.arange(n_steps + 1)
        n_distinct = (taus.shape[0] - 1) // 2 + 1
        if taus.shape[0] < 3 or self.n_frequencies > n_distinct:
            raise ValueError(
                f"n_frequencies={self.n_frequencies} needs a longer tau grid: {taus.shape[0]} "
                f"samples give {n_distinct} distinct frequencies"
            )
        self.taus_ = taus

    def _feature_names(self):
        return [f"sihks_f{f}" for f in range(self.n_frequencies)]

    def _summarize(self, spectrum):
        # The log makes the global SIHKS depend on every vertex and on the tau grid
        # learned in fit: no O(k) summary exists, so SIHKS keeps the whole spectra.
        return spectrum

    def _from_summary(self, summary, position):
        raise ValueError(
            f"{shape_name(summary, position)}: SIHKS needs the eigenvectors, which a "
            "SpectrumSummary does not keep; pass Spectrum objects or meshes"
        )

    def _describe(self, spectra):
        return np.vstack([self._global(s) for s in spectra])

    def _global(self, spectrum) -> np.ndarray:
        heat = np.exp(-np.outer(spectrum.eigenvalues, self.alpha ** self.taus_))  # (k, T)
        total = np.zeros(self.n_frequencies)
        for start in range(0, spectrum.n_vertices, _CHUNK):
            block = slice(start, start + _CHUNK)
            total += spectrum.vertex_areas[block] @ self._vertex_sihks(
                spectrum.eigenvectors[block], heat)
        return total / spectrum.total_area

    def _vertex_sihks(self, eigenvectors, heat) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            log_h = np.log(np.square(eigenvectors) @ heat)
        return np.abs(np.fft.rfft(np.diff(log_h, axis=1), axis=1))[:, : self.n_frequencies]
