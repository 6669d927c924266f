"""The Laplace-Beltrami operators of a triangle mesh: cotangent stiffness and lumped mass.

Sign convention: ``W = -igl.cotmatrix(V, F)`` is the symmetric positive
semi-definite cotangent stiffness matrix (libigl's ``cotmatrix`` itself is
negative semi-definite) and ``A`` the lumped (diagonal) mass matrix, so that
``W phi = lambda A phi`` has eigenvalues ``lambda_1 <= lambda_2 <= ...`` with
``lambda_1 = 0`` (the constant function; a computed one is 0 to rounding).
The stiffness is built on the input triangles (``laplacian="cotan"``) or on their
intrinsic Delaunay triangulation (``laplacian="intrinsic_delaunay"``).
"""

from __future__ import annotations

import igl
import numpy as np
import scipy.sparse as sp

from ..mesh import TriMesh, coordinate_scale, min_angle_degrees

__all__ = ["LAPLACIANS", "MASS_TYPES", "MIN_INTRINSIC_DELAUNAY_ANGLE",
           "laplace_beltrami_operators"]

MASS_TYPES = {
    "voronoi": igl.MASSMATRIX_TYPE_VORONOI,
    "barycentric": igl.MASSMATRIX_TYPE_BARYCENTRIC,
}
LAPLACIANS = ("cotan", "intrinsic_delaunay")


#: Smallest triangle angle (degrees) that ``laplacian="intrinsic_delaunay"`` accepts. Below it
#: the edge-flip test is decided by round-off and libigl's flip loop need not end; the
#: needle triangles of real scans (about 0.7 degrees) pass.
MIN_INTRINSIC_DELAUNAY_ANGLE = 1e-4


def laplace_beltrami_operators(mesh: TriMesh, *, mass: str = "voronoi", laplacian: str = "cotan"):
    """Stiffness ``W`` and lumped mass diagonal ``a`` of ``mesh``.

    Parameters
    ----------
    mesh : TriMesh
        The mesh, used as given (:func:`compute_spectrum` validates it first).
    mass : {"voronoi", "barycentric"}, default="voronoi"
        ``igl.massmatrix`` type: mixed Voronoi areas (Meyer et al. 2003, the
        paper's choice) or one third of the incident triangle areas.
    laplacian : {"cotan", "intrinsic_delaunay"}, default="cotan"
        ``W = -igl.cotmatrix(V, F)``, or the cotangent matrix of the intrinsic
        Delaunay triangulation of the same surface
        (``igl.intrinsic_delaunay_cotmatrix``), whose weights are non-negative
        and robust to needle triangles. The mass matrix is built on the input
        triangles in both cases. The intrinsic Delaunay flips need triangles whose
        smallest angle is at least ``MIN_INTRINSIC_DELAUNAY_ANGLE`` (1e-4 degrees, a
        scale-invariant bound); a mesh with a flatter triangle is refused.

    Returns
    -------
    W : scipy.sparse.csr_matrix of shape (m, m)
        Symmetric positive semi-definite, ``W @ 1 = 0``:
        ``W_ij = -(cot alpha_ij + cot beta_ij) / 2`` for each edge ``ij``.
    a : ndarray of shape (m,)
        Vertex areas, the diagonal of ``A``; ``a.sum()`` is the surface area.

    Raises
    ------
    ValueError
        With ``laplacian="intrinsic_delaunay"``, if a triangle has an angle below
        ``MIN_INTRINSIC_DELAUNAY_ANGLE`` degrees (the message names the mesh, the
        triangle and its angle); if the vertex areas cannot be represented in float64
        (coordinates beyond about ``1e+-153``).

    See Also
    --------
    compute_spectrum : The eigenpairs of the pencil ``(W, diag(a))``.

    Notes
    -----
    The cotangent stiffness is the Dirichlet energy of piecewise-linear functions
    (Pinkall & Polthier [1]_); the Voronoi mass is the mixed area of Meyer et al.
    [2]_. The intrinsic Delaunay Laplacian is Bobenko & Springborn's [3]_, built by
    intrinsic edge flips (Fisher et al. [4]_; see Sharp et al. [5]_ for the
    intrinsic-triangulation view).

    libigl works on the coordinates divided by ``u``, the power of two at or below
    their largest magnitude; the cotangent weights do not depend on the scale and the
    areas are multiplied back by ``u^2``. Division by a power of two is exact, so for
    coordinates of ordinary size the operators are bit for bit libigl's on the input,
    while a bone given in units of 1e-80 or 1e+80 does not under- or overflow inside
    libigl (squared lengths, Heron's products of four lengths).

    References
    ----------
    .. [1] U. Pinkall and K. Polthier, "Computing discrete minimal surfaces and their
       conjugates", Experimental Mathematics 2(1):15-36, 1993.
    .. [2] M. Meyer, M. Desbrun, P. Schroeder and A. H. Barr, "Discrete
       differential-geometry operators for triangulated 2-manifolds", in Visualization
       and Mathematics III, Springer, 35-57, 2003.
    .. [3] A. I. Bobenko and B. A. Springborn, "A discrete Laplace-Beltrami operator for
       simplicial surfaces", Discrete & Computational Geometry 38(4):740-756, 2007.
    .. [4] M. Fisher, B. Springborn, P. Schroeder and A. I. Bobenko, "An algorithm for
       the construction of intrinsic Delaunay triangulations with applications to
       digital geometry processing", Computing 81(2-3):199-213, 2007.
    .. [5] N. Sharp, Y. Soliman and K. Crane, "Navigating intrinsic triangulations",
       ACM Transactions on Graphics 38(4):55, 2019.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_gsgw.datasets import make_icosphere
    >>> from sklearn_gsgw.spectrum import laplace_beltrami_operators
    >>> W, a = laplace_beltrami_operators(make_icosphere(2))
    >>> W.shape, a.shape
    ((162, 162), (162,))
    >>> bool(abs(W - W.T).max() == 0), bool(np.allclose(W @ np.ones(162), 0))
    (True, True)
    >>> print(f"surface area {a.sum():.4f} (the unit sphere: {4 * np.pi:.4f})")
    surface area 12.3298 (the unit sphere: 12.5664)
    """
    if mass not in MASS_TYPES:
        raise ValueError(f"mass must be one of {sorted(MASS_TYPES)}, got {mass!r}")
    if laplacian not in LAPLACIANS:
        raise ValueError(f"laplacian must be one of {LAPLACIANS}, got {laplacian!r}")
    V, F = mesh.vertices, mesh.faces
    unit = coordinate_scale(V)
    if unit != 1.0:
        V = V / unit
    if laplacian == "cotan":
        L = igl.cotmatrix(V, F)
    else:
        _check_flippable(mesh)
        L = igl.intrinsic_delaunay_cotmatrix(V, F)[0]
    L = sp.csc_matrix(L)
    # W = -(L + L^T) / 2: exact symmetry (libigl's L is symmetric up to round-off); the
    # transpose of a CSC matrix is a CSR view, so one conversion and one sum
    W = L.tocsr() + L.T
    W.data *= -0.5
    if W.shape[0] < mesh.n_vertices:  # intrinsic Delaunay ends at the largest used index
        W.resize((mesh.n_vertices, mesh.n_vertices))
    a = _padded(np.asarray(igl.massmatrix(V, F, MASS_TYPES[mass]).diagonal(), dtype=np.float64),
                mesh.n_vertices)
    if unit != 1.0:
        scaled = a * (unit * unit)
        if np.any((a > 0) & ~((scaled >= np.finfo(np.float64).tiny) & (scaled < np.inf))):
            raise ValueError(
                f"{mesh.name}: coordinates of magnitude {np.max(np.abs(mesh.vertices)):.1e} "
                "give vertex areas that float64 cannot represent (beyond its normal range); "
                "rescale the mesh, e.g. to millimetres"
            )
        a = scaled
    return W, a


def _padded(a: np.ndarray, m: int) -> np.ndarray:
    """``a`` with zeros appended up to length ``m``: libigl's mass matrix ends at the largest
    vertex index a triangle uses, so trailing unreferenced vertices get area 0 (which the
    solver refuses by name) instead of a shape mismatch with W."""
    return a if a.shape[0] >= m else np.concatenate([a, np.zeros(m - a.shape[0])])


def _check_flippable(mesh: TriMesh) -> None:
    """Refuse triangles too flat for the intrinsic Delaunay flips (scale-invariant)."""
    angle, face = min_angle_degrees(mesh.vertices, mesh.faces)
    if not angle >= MIN_INTRINSIC_DELAUNAY_ANGLE:
        raise ValueError(
            f"{mesh.name}: laplacian='intrinsic_delaunay' needs triangles with angles of at "
            f"least {MIN_INTRINSIC_DELAUNAY_ANGLE:g} degrees, but triangle {face} has a minimum "
            f"angle of {angle:.3g} degrees; remove the near-degenerate triangles (e.g. collapse "
            "their shortest edge) or use laplacian='cotan'"
        )
