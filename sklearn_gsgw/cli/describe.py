"""``gsgw describe``: the checks, spectrum and GSGW of one mesh file.

:func:`run` prints the mesh check report (and the repairs, with ``--repair``), the
surface area, the first Laplace-Beltrami eigenvalues and a summary of the GSGW vector;
``--out`` writes the (repaired) mesh, ``--save`` the full GSGW vector, and
``--template`` adds the correspondence checks of a template mapped onto the mesh. Where
``--out`` and ``--save`` write is checked before the mesh is read.
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd

from .._filesystem import check_writable_folder
from ..correspondence.describe import describe_correspondence
from ..descriptors import GSGWTransformer
from ..io import WRITE_FORMATS, load_mesh, save_mesh
from ..mesh import validate_mesh
from ..spectrum import LBOSpectrum
from ..study.console import described_check, say


def _check_outputs(args) -> None:
    """A ValueError or OSError for an ``--out`` or ``--save`` file that cannot be written
    (a missing or read-only folder, a format ``--out`` cannot write, the input file), so
    that it comes before the report, not after it."""
    if args.out is not None:
        if args.out.suffix.lower() not in WRITE_FORMATS:
            raise ValueError(f"{args.out}: --out cannot write "
                             f"{args.out.suffix or 'a file without a suffix'!r}; it writes "
                             f"{', '.join(WRITE_FORMATS)}")
        if args.out.exists() and args.mesh.exists() and os.path.samefile(args.out, args.mesh):
            raise ValueError(f"{args.out}: --out is the input file; write the mesh to "
                             "another file")
    for path, option, what in ((args.out, "--out", "the mesh"),
                               (args.save, "--save", "the GSGW")):
        if path is None:
            continue
        folder = path.parent
        if not folder.exists():
            raise ValueError(f"{path}: the folder {folder} does not exist; create it or "
                             f"choose another {option}")
        check_writable_folder(folder, what=what, hint=f"choose another {option}")


def _write_mesh(mesh, args) -> None:
    """``--out``: the (repaired) mesh to a file."""
    save_mesh(mesh, args.out)
    say(f"mesh written to {args.out} ({mesh.n_vertices} vertices, {mesh.n_faces} triangles)")


def run(args) -> int:
    """Run ``gsgw describe`` with the parsed options ``args``; return the exit status."""
    _check_outputs(args)
    mesh = load_mesh(args.mesh)
    say(validate_mesh(mesh))  # the input's facts and problems, once
    mesh, report = described_check(mesh, repair=args.repair)
    if report.changed:
        say(f"  repaired: {report.repair_summary()}")
        say(f"  after repair: {mesh.n_vertices} vertices, {mesh.n_faces} triangles; problems: "
            "none")
    if args.out is not None:
        _write_mesh(mesh, args)
    spectrum = LBOSpectrum(n_eigs=args.n_eigs).fit_transform([mesh])[0]
    say(f"\nsurface area: {spectrum.total_area:.6g}")
    with np.printoptions(precision=6, linewidth=100):
        say(f"first {spectrum.n_eigs} Laplace-Beltrami eigenvalues:")
        say(spectrum.eigenvalues)
        gsgw = GSGWTransformer(resolution=args.resolution)
        code = gsgw.fit_transform([spectrum])[0]
        say(f"\nGSGW (R = {args.resolution}, {code.size} features, seed weighting): "
            f"min {code.min():.6g}, max {code.max():.6g}")
        say(f"{code[:10]} {'...' if code.size > 10 else ''}")
    if args.save is not None:
        pd.DataFrame({"feature": gsgw.get_feature_names_out(), "value": code}).to_csv(
            args.save, index=False)
        say(f"GSGW written to {args.save}")
    if args.template is not None:
        say("\n" + describe_correspondence(mesh, args.template))
    return 0
