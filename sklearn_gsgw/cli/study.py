"""``gsgw study``: the population study on the user's meshes.

:func:`run` checks the ``--cache`` folder, loads DATA (a manifest ``.csv``, a folder
matched by ``--pattern``, or a folder in the wrist-database layout), selects the sides
and bones, checks that the group and covariate columns exist and have a value for every
subject, and runs the study through
:func:`~sklearn_gsgw.cli.reporting.run_and_report` with the options of the command line.
"""

from __future__ import annotations

from .._filesystem import check_writable_folder
from .._messages import listing
from ..datasets import load_manifest, load_mesh_folder, load_wrist_database, select_meshes
from ..study.sides import POOLED
from ..study.table_checks import check_columns, subjects_missing
from .reporting import run_and_report


def _data_source(args) -> str:
    """Where the group and covariate columns of DATA come from, for the messages."""
    if args.metadata is not None:
        return str(args.metadata)
    if args.data.suffix.lower() == ".csv":
        return "the manifest"
    return f"{args.data} (no --metadata CSV was given)"


def _load_study_table(args):
    """The mesh table of DATA: a manifest .csv, a --pattern folder or a database folder."""
    if args.data.suffix.lower() == ".csv":
        if args.pattern is not None:
            raise ValueError(f"{args.data}: --pattern applies to a folder, not a manifest")
        table = load_manifest(args.data, metadata=args.metadata)
    elif args.pattern is not None:
        table = load_mesh_folder(args.data, args.pattern, metadata=args.metadata,
                                 strict=args.strict)
    else:
        table = load_wrist_database(args.data, metadata=args.metadata, strict=args.strict)
    sides = None if args.sides == (POOLED,) else args.sides
    return select_meshes(table, sides=sides, bones=args.bones)


def _check_filled(table, args) -> None:
    """A ValueError naming the subjects without a group or covariate value, and how to
    fix it from the command line: fill the value in the CSV it comes from, leave the
    covariate out, or (in a manifest) delete those subjects' rows."""
    source = args.metadata if args.metadata is not None else args.data
    in_manifest = args.metadata is None and args.data.suffix.lower() == ".csv"
    for column in [args.group_column, *(args.covariates or ())]:
        if not table[column].isna().any():
            continue
        subjects = subjects_missing(table, column)
        covariate = column != args.group_column
        fixes = [f"fill it in {source}"]
        if in_manifest:
            whole = all(" (only its " not in subject for subject in subjects)
            rows = "those subjects' rows" if whole else "those rows"
            fixes.append(f"delete {rows} from {source}")
        if covariate:
            fixes.append(f"leave {column!r} out of --covariates")
        fix = ", ".join(fixes[:-1]) + f" or {fixes[-1]}" if len(fixes) > 1 else fixes[0]
        raise ValueError(f"{'covariate' if covariate else 'group column'} {column!r} is "
                         f"missing for {len(subjects)} subject(s): {listing(subjects)}; "
                         f"{fix}")


def run(args) -> int:
    """Run ``gsgw study`` with the parsed options ``args``; return the exit status."""
    if args.cache is not None:  # before the meshes are read
        check_writable_folder(args.cache, what="the spectrum cache",
                              hint="choose another --cache folder")
    table = _load_study_table(args)
    check_columns(table, [args.group_column, *(args.covariates or ())],
                  source=_data_source(args))
    _check_filled(table, args)
    return run_and_report(
        table, args, group_column=args.group_column, descriptors=args.descriptors,
        n_eigs=args.n_eigs, resolution=args.resolution, n_components=args.n_components,
        n_permutations=args.n_permutations or 1000, statistic=args.statistic,
        memory=args.cache, on_error=args.on_error, covariates=args.covariates, test=args.test,
        on_invalid="repair" if args.repair else "raise",
        sides=POOLED if args.sides == (POOLED,) else "separate",
        allow_duplicate_meshes=args.allow_duplicate_meshes)
