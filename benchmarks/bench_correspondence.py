"""Correspondence accuracy and time per method, and the vertex-wise test under the maps.

Data: for each bone of the synthetic cohort (``make_carpal_cohort``, 10 F + 10 M, right
wrist), the template is subject 1's original mesh (2,562 vertices); each other subject is
generated at its own resolution (2,000-3,200 vertices: the same surface on another
sphere), its vertices shuffled, and turned by a random angle up to 30 degrees about a
random axis. The truth of template vertex i on a subject is ``CarpalSurface.points`` at
the direction of vertex i, moved with the subject. Error = mean distance to the truth over
the template vertices / sqrt(area of the subject).

Methods (the per-pair time is the median over the subjects, one BLAS thread; ratios
against ``icp``, the default, measured in the same run):

- ``icp``: ``BoneCorrespondence(template=...)``: multi-start similarity ICP from the
  common frame, point-to-plane polish, projection (the default);
- ``icp+nonrigid``: the same with ``refine="nonrigid"`` (smooth deformation);
- ``icp+zoomout``: the ICP map refined by ZoomOut (Melzi et al. 2019) on the project's own
  Laplace-Beltrami eigenvectors (k = 6 -> 30), then a similarity fitted to it and the
  projection (written here, ~20 lines: the method pyFM implements);
- ``oracle pose``: the similarity fitted to the true correspondence, then the projection
  (a lower bound: what the projection step adds when the pose is right).

Then, per bone, ``VertexwiseGroupTest`` (1,000 permutations) on the ``icp`` maps and on
the true correspondence (the cohort's meshes at one resolution, vertex i = direction i):
the share of the true effect region (top 15 % of |effect|) found, the share of near-zero
vertices (|effect| <= 10 % of its maximum) flagged, and the rank correlation with the
truth; and R^2 of the least-squares fit of the true normal effect by the normal fields of
the rigid motions (the part a surface registration takes for a pose difference).

Finally the time per pair at 5,000 template vertices on the real capitate (one core).

Run: ``python benchmarks/bench_correspondence.py [--bones tpm cap ...] [--zoomout-bones
tpm cap]`` (``--quick``: two bones, 8 subjects, no ZoomOut). Results:
``benchmarks/results/bench_correspondence.{json,md}``.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from _common import (
    RESULTS,
    SHARED_MESHES,
    machine_info,
    machine_markdown,
    markdown_table,
    write_results,
)
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from scipy.stats import spearmanr
from threadpoolctl import threadpool_limits

from sklearn_gsgw.correspondence import BoneCorrespondence
from sklearn_gsgw.correspondence._geometry import closest_points
from sklearn_gsgw.datasets import (
    CARPAL_BONES,
    CarpalSurface,
    carpal_shape_effect,
    make_carpal_cohort,
    make_sphere,
)
from sklearn_gsgw.mesh import TriMesh
from sklearn_gsgw.mesh.geometry import face_areas, vertex_areas
from sklearn_gsgw.procrustes import similarity_procrustes
from sklearn_gsgw.spectrum import compute_spectrum
from sklearn_gsgw.stats import VertexwiseGroupTest

N_TEMPLATE = 2562


def cohort(bone, n_subjects, rng):
    base = make_carpal_cohort(10, 10, N_TEMPLATE, bones=[bone], truth=True)
    base = base[base.side == "R"].reset_index(drop=True)
    rows = np.r_[0, np.linspace(1, 19, n_subjects - 1).round().astype(int)]
    directions = np.asarray(make_sphere(N_TEMPLATE).vertices)
    subjects = []
    for row in rows[1:]:
        n = int(rng.integers(2000, 3200))
        table = make_carpal_cohort(10, 10, n, bones=[bone])
        mesh = table[table.side == "R"].reset_index(drop=True).mesh[row]
        perm = rng.permutation(n)
        V, F = np.asarray(mesh.vertices)[perm], np.argsort(perm)[np.asarray(mesh.faces)]
        axis = rng.normal(size=3)
        R = Rotation.from_rotvec(np.radians(rng.uniform(0, 30)) * axis
                                 / np.linalg.norm(axis)).as_matrix()
        centre = V.mean(axis=0)
        truth = (base.truth[row].points(directions) - centre) @ R.T + centre
        subjects.append((TriMesh((V - centre) @ R.T + centre, F, mesh.name), truth))
    return base, rows, subjects


def error(points, truth, mesh):
    area = face_areas(np.asarray(mesh.vertices), np.asarray(mesh.faces)).sum()
    return float(np.linalg.norm(points - truth, axis=1).mean() / np.sqrt(area))


def error_without_pose(points, truth, mesh):
    """:func:`error` after the best similarity of ``points`` onto ``truth``."""
    return error(similarity_procrustes(points, truth).apply(points), truth, mesh)


def zoomout(template_spectrum, subject_spectrum, t2s, k0=6, k=30, step=2):
    """ZoomOut: the point-to-point map refined by spectral upsampling (vertex indices)."""
    PhiT, area = template_spectrum.eigenvectors[:, 1:], template_spectrum.vertex_areas
    PhiS = subject_spectrum.eigenvectors[:, 1:]
    for size in range(k0, k + 1, step):
        C = PhiT[:, :size].T @ (area[:, None] * PhiS[t2s, :size])
        _, t2s = cKDTree(PhiS[:, :size]).query(PhiT[:, :size] @ C)
    return t2s


def run_methods(template, subjects, methods):
    rows = {name: {"errors": [], "errors_without_pose": [], "times": []} for name in methods}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        models = {"icp": BoneCorrespondence(template=template).fit([template]),
                  "icp+nonrigid": BoneCorrespondence(template=template, refine="nonrigid")
                  .fit([template])}
    spectrum = (compute_spectrum(template, 31, normalize_area=True)
                if "icp+zoomout" in methods else None)
    V = np.asarray(template.vertices)
    a = vertex_areas(V, np.asarray(template.faces))
    for mesh, truth in subjects:
        W, G = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        for name in methods:
            start = time.perf_counter()
            if name in models:
                points = models[name].transform([mesh])[0]
            elif name == "icp+zoomout":
                icp = models["icp"].transform([mesh])[0]
                t2s = cKDTree(W).query(icp)[1]
                t2s = zoomout(spectrum, compute_spectrum(mesh, 31, normalize_area=True), t2s)
                pose = similarity_procrustes(V, W[t2s], a)
                points = closest_points(pose.apply(V), W, G)[2]
            else:  # oracle pose
                points = closest_points(similarity_procrustes(V, truth).apply(V), W, G)[2]
            rows[name]["times"].append(time.perf_counter() - start)
            rows[name]["errors"].append(error(points, truth, mesh))
            rows[name]["errors_without_pose"].append(error_without_pose(points, truth, mesh))
    return rows


def rigid_share(bone):
    """R^2 of the true normal effect fitted by the normal fields of rigid motions."""
    u = np.asarray(make_sphere(N_TEMPLATE).vertices)
    P, effect = carpal_shape_effect(bone, u)
    N = CarpalSurface(bone, "R", 1.0, 0.0, np.zeros(21), 0.0).normals(u)
    B = np.column_stack([N, np.cross(P - P.mean(axis=0), N)])
    fitted = B @ np.linalg.lstsq(B, effect, rcond=None)[0]
    return float(1 - np.sum((effect - fitted) ** 2) / np.sum((effect - effect.mean()) ** 2))


def localisation(Y, sex, template, truth):
    test = VertexwiseGroupTest(n_permutations=1000, random_state=0).fit(Y, sex,
                                                                        template=template)
    region = np.abs(truth) >= np.quantile(np.abs(truth), 0.85)
    near_zero = np.abs(truth) <= 0.1 * np.abs(truth).max()
    return {"found": float(test.significant_[region].mean()),
            "flagged": float(test.significant_[near_zero].mean()),
            "spearman": float(spearmanr(test.effect_, truth)[0])}


def bone_case(bone, n_subjects, methods, rng):
    base, rows, subjects = cohort(bone, n_subjects, rng)
    template = base.mesh[0]
    results = run_methods(template, subjects, methods)
    truth = carpal_shape_effect(bone, make_sphere(N_TEMPLATE).vertices)[1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        Y = BoneCorrespondence(template=template).fit_transform(
            [template, *[m for m, _ in subjects]])
    sex = base.sex.to_numpy()[rows]
    true_Y = np.stack([m.vertices for m in base.mesh[rows]])
    return {"methods": results, "maps": localisation(Y, sex, template, truth),
            "truth": localisation(true_Y, sex, template, truth),
            "rigid_share": rigid_share(bone)}


def real_timing(repeat):
    """Per-pair time at 5,000 template vertices: the real capitate remeshed as template,
    mapped onto the full-resolution capitate and the Brown database capitate."""
    from sklearn_gsgw.io import load_mesh

    paths = [SHARED_MESHES / "ControlSample1_R_Capitate_Mesh.vtk",
             SHARED_MESHES / "14819_cap_R.iv"]
    if not all(p.is_file() for p in paths):
        print("real meshes absent: per-pair timing at 5,000 vertices skipped")
        return None
    meshes = [load_mesh(p) for p in paths]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = BoneCorrespondence(template="medoid", n_vertices=5000).fit(meshes[:1])
        times = []
        for _ in range(repeat):
            for mesh in meshes:
                start = time.perf_counter()
                model.transform([mesh])
                times.append(time.perf_counter() - start)
    return {"n_vertices": model.n_vertices_, "median_s": float(np.median(times)),
            "raw_s": times}


def markdown(payload) -> str:
    lines = [machine_markdown(payload["machine"]), "",
             "## Correspondence error (mean / max over subjects, units of sqrt(area)) and "
             "time per pair", ""]
    header = ["bone", "method", "mean error", "max error",
              "mean / max, similarity removed", "time/pair", "time vs icp"]
    rows = []
    for bone, case in payload["bones"].items():
        base_time = np.median(case["methods"]["icp"]["times"])
        for name, result in case["methods"].items():
            t = np.median(result["times"])
            unposed = result["errors_without_pose"]
            rows.append([bone, name, f"{np.mean(result['errors']):.4f}",
                         f"{np.max(result['errors']):.4f}",
                         f"{np.mean(unposed):.4f} / {np.max(unposed):.4f}", f"{t:.3f} s",
                         f"{t / base_time:.2f}"])
    lines += [markdown_table(header, rows), "",
              "## Vertex-wise test: true effect region found / near-zero flagged / rank "
              "correlation", ""]
    header = ["bone", "rigid-like share of the effect (R^2)", "icp maps", "true maps"]
    rows = [[bone, f"{case['rigid_share']:.2f}",
             "{found:.2f} / {flagged:.3f} / {spearman:.3f}".format(**case["maps"]),
             "{found:.2f} / {flagged:.3f} / {spearman:.3f}".format(**case["truth"])]
            for bone, case in payload["bones"].items()]
    lines.append(markdown_table(header, rows))
    if payload.get("real"):
        real = payload["real"]
        lines += ["", f"Per pair at {real['n_vertices']} template vertices (real capitates, "
                      f"one core): median {real['median_s']:.3f} s."]
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bones", nargs="*", default=list(CARPAL_BONES),
                        help="bones to measure (none: only the timing on real capitates)")
    parser.add_argument("--zoomout-bones", nargs="*", default=["tpm", "cap"])
    parser.add_argument("--subjects", type=int, default=20)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    if args.quick:
        args.bones, args.zoomout_bones, args.subjects = ["tpm", "cap"], [], 8
    payload = {"machine": machine_info(), "bones": {}}
    with threadpool_limits(1):
        for bone in args.bones:
            methods = ["icp", "icp+nonrigid", "oracle pose"]
            if bone in args.zoomout_bones:
                methods.insert(2, "icp+zoomout")
            start = time.perf_counter()
            payload["bones"][bone] = bone_case(bone, args.subjects, methods,
                                               np.random.default_rng(0))
            print(f"{bone}: {time.perf_counter() - start:.0f} s", flush=True)
        payload["real"] = real_timing(1 if args.quick else 3)
    text = markdown(payload)
    print(text)
    write_results(RESULTS, "bench_correspondence", payload, text)


if __name__ == "__main__":
    main()
