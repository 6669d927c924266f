"""Bounded memory for ``laplacian="intrinsic_delaunay"`` on near-degenerate triangles: an
icosphere(4) with 41 edges split at 1e-9 of their length (minimum angle 4e-8 degrees, which
validation accepts) is refused, by a scale-invariant angle bound, before libigl's edge flips
(whose loop need not end on such triangles) are called.
"""

from __future__ import annotations

import inspect
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from sklearn_gsgw import LBOSpectrum
from sklearn_gsgw.datasets import make_icosphere
from sklearn_gsgw.mesh import TriMesh, min_angle_degrees
from sklearn_gsgw.spectrum import MIN_INTRINSIC_DELAUNAY_ANGLE, laplace_beltrami_operators
from tests.helpers.shared_data import shared_mesh_path

MEMORY_LIMIT = 3 * 1024**3  # bytes of address space for the subprocess


def split_edges(vertices, faces, n_edges=41, fraction=1e-9, seed=2):
    """Split ``n_edges`` random edges, one after another, at ``fraction`` of their length."""
    V = [np.asarray(v, dtype=float) for v in vertices]
    F = [list(f) for f in faces]
    rng = np.random.default_rng(seed)
    for _ in range(n_edges):
        edges = {}
        for index, face in enumerate(F):
            for corner in range(3):
                edge = tuple(sorted((face[corner], face[(corner + 1) % 3])))
                edges.setdefault(edge, []).append(index)
        interior = [edge for edge, incident in edges.items() if len(incident) == 2]
        i, j = interior[rng.integers(len(interior))]
        if rng.random() < 0.5:
            i, j = j, i
        new = len(V)
        V.append(V[i] + fraction * (V[j] - V[i]))
        for index in edges[tuple(sorted((i, j)))]:
            face = F[index]
            other = list(face)
            face[face.index(j)] = new
            other[other.index(i)] = new
            F.append(other)
    return np.array(V), np.array(F)


def test_smallest_angle_matches_a_naive_loop():
    V, F = split_edges(make_icosphere(2).vertices, make_icosphere(2).faces, n_edges=3,
                       fraction=1e-3)
    angles = []
    for f in F:
        for c in range(3):
            u, w = V[f[(c + 1) % 3]] - V[f[c]], V[f[(c + 2) % 3]] - V[f[c]]
            cosine = np.dot(u, w) / np.linalg.norm(u) / np.linalg.norm(w)
            angles.append(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))
    naive = min(angles)
    angle, face = min_angle_degrees(V, F)
    assert angle == pytest.approx(naive, rel=1e-6)
    assert min(angles[3 * face:3 * face + 3]) == pytest.approx(naive, rel=1e-6)


@pytest.mark.slow
def test_the_issues_mesh_is_refused_in_a_memory_limited_subprocess():
    """Run where a regression cannot take the test session down: 3 GB of address space."""
    script = textwrap.dedent(f"""
        import resource
        resource.setrlimit(resource.RLIMIT_AS, ({MEMORY_LIMIT}, {MEMORY_LIMIT}))
        import numpy as np
        from sklearn_gsgw import LBOSpectrum
        from sklearn_gsgw.datasets import make_icosphere
        """) + textwrap.dedent(inspect.getsource(split_edges)) + textwrap.dedent("""
        sphere = make_icosphere(4)
        V, F = split_edges(sphere.vertices, sphere.faces)
        try:
            LBOSpectrum(laplacian="intrinsic_delaunay").fit_transform([(V, F)])
        except ValueError as exc:
            print("refused:", exc)
        else:
            print("solved")
        """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, check=False)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("refused: X[0]: laplacian='intrinsic_delaunay' needs"), out.stdout
    assert "minimum angle of 3.96e-08 degrees" in out.stdout


@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
def test_the_bound_is_scale_invariant(scale):
    sphere = make_icosphere(3)
    flat = TriMesh(*split_edges(sphere.vertices * scale, sphere.faces, n_edges=5,
                                fraction=1e-9), "flat")
    with pytest.raises(ValueError, match=r"^flat: .* minimum angle of [0-9.e+-]+ degrees"):
        laplace_beltrami_operators(flat, laplacian="intrinsic_delaunay")
    laplace_beltrami_operators(flat, laplacian="cotan")  # the cotangent Laplacian is unaffected
    fine = TriMesh(*split_edges(sphere.vertices * scale, sphere.faces, n_edges=5,
                                fraction=1e-3), "fine")
    assert min_angle_degrees(fine.vertices, fine.faces)[0] > MIN_INTRINSIC_DELAUNAY_ANGLE
    W, a = laplace_beltrami_operators(fine, laplacian="intrinsic_delaunay")
    assert np.all(np.isfinite(W.data)) and abs(W @ np.ones(W.shape[0])).max() < 1e-8


@pytest.mark.shared_data
def test_needle_triangles_of_a_real_scan_still_pass():
    """The wrist-database capitate has needle triangles (0.7 degrees): accepted."""
    path = shared_mesh_path("14819_cap_R.iv")
    spectra = LBOSpectrum(n_eigs=10, laplacian="intrinsic_delaunay").fit_transform([str(path)])
    assert spectra[0].n_eigs == 10
