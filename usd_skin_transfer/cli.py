"""``usdskintransfer``: command-line front door over :func:`transfer_stage` and ``run_batch``.

``usdskintransfer STAGE ...`` binds one stage; ``usdskintransfer batch PATH...``
runs many on Dask; ``usdskintransfer apply-api STAGE PRIM...`` authors settings.
A subcommand is recognised only as the first argument.

Exit status: 0 when every garment is bound or left alone on purpose (every
stage done or up to date), 1 on an error (one ``usdskintransfer: error: ...``
line on stderr), 2 on a usage error.
"""

import argparse
import logging
import sys

from . import __version__
from .console import configure_logging
from .errors import SettingsError, SkinTransferError
from .settings import DEFAULT_SETTINGS, ISLAND_POLICIES, PRUNE_MODES, SOLVERS
from .usd.combinations import MAX_COMBINATIONS, SCOPES
from .usd.diagnostics import usd_diagnostics_logged

PROG = "usdskintransfer"
log = logging.getLogger(__name__)

# (flag, TransferSettings field, argparse keyword arguments); one per field.
_SETTING_FLAGS = (
    ("--max-distance-ratio", "max_distance_ratio", dict(type=float, metavar="R",
     help="matching distance as a fraction of the garment's bbox diagonal")),
    ("--max-angle", "max_angle", dict(type=float, metavar="DEG",
     help="largest garment/body normal angle for a match, degrees")),
    ("--allow-flipped-normals", "allow_flipped_normals", dict(action=argparse.BooleanOptionalAction,
     help="also match normals pointing the opposite way")),
    ("--inner-layers", "inner_layers", dict(action=argparse.BooleanOptionalAction,
     help="match the inner layer of garments with thickness though its normals face the body")),
    ("--smooth-steps", "smooth_steps", dict(type=int, metavar="N", help="smoothing sweeps")),
    ("--smooth-strength", "smooth_strength", dict(type=float, metavar="S",
     help="blend factor of one smoothing sweep, 0..1")),
    ("--relax-reach", "relax_reach", dict(type=float, metavar="R",
     help="relax the whole garment after smoothing: blends narrower than R x D widen toward it "
          "(default 0: off; 1 is measured in docs/quality.md, at about 1.5x the time on a large garment)")),
    ("--relax-contact-reach", "relax_contact_reach", dict(type=float, metavar="R",
     help="the same reach for points in contact with the body")),
    ("--max-influences", "max_influences", dict(type=int, metavar="K",
     help="influences per point; 0 = the body's maximum")),
    ("--prune", "prune", dict(choices=PRUNE_MODES, help="how influences are cut to K")),
    ("--dirichlet-weight", "dirichlet_weight", dict(type=float, metavar="W",
     help="weight of the Dirichlet term in the inpainting energy")),
    ("--closest-prior", "closest_prior", dict(type=float, metavar="MU",
     help="pull of inpainted points toward their closest-point weights (0: pure inpainting)")),
    ("--pull-reach", "pull_reach", dict(type=float, metavar="R",
     help="points whose normals pass the angle test are pulled up to R x D off the body (1: only within D)")),
    ("--contact-width", "contact_width", dict(type=float, metavar="W",
     help="points within W x D of the body are in contact: the pull fades over it, smoothing leaves them, "
          "only they can be inner layers")),
    ("--island-policy", "island_policy", dict(choices=ISLAND_POLICIES,
     help="fallback for garment pieces with no matched point")),
    ("--solver", "solver", dict(choices=SOLVERS, help="sparse Cholesky backend")),
)


#: Subcommands, each recognised only as the first argument.
SUBCOMMANDS = ("batch", "apply-api")


def _transfer_parser():
    parser = argparse.ArgumentParser(
        prog=PROG, description="Bind garments to their body's UsdSkel skeleton with weights "
        "transferred from the body. Subcommands: 'batch PATH...' (many stages on Dask), "
        "'apply-api STAGE PRIM...'.")
    parser.add_argument("stage", help="stage file (.usda/.usdc/.usd/.usdz)")
    parser.add_argument("-o", "--output", metavar="OUT",
                        help="write an overlay layer sublayering STAGE instead of editing in place")
    parser.add_argument("--dry-run", action="store_true", help="compute and report, write nothing")
    parser.add_argument("--garment", action="append", metavar="PATH", help="only this garment (repeatable)")
    parser.add_argument("--body", action="append", metavar="PATH", help="only this body mesh (repeatable)")
    _existing_flags(parser)
    _variant_flags(parser)
    parser.add_argument("--report", metavar="FILE", help="write a JSON report")
    parser.add_argument("--report-dir", metavar="DIR", help="write report.json (and pictures) here")
    parser.add_argument("--quality", action="store_true", help="compute quality metrics into the report")
    parser.add_argument("--truth", metavar="NPZ",
                        help="reference weights (joints + one array per prim path): adds the error "
                             "against them to the quality figures")
    _common_flags(parser)
    _setting_flags(parser)
    return parser


def _existing_flags(parser):
    parser.add_argument("--on-existing", choices=("skip", "overwrite", "error"), default="skip",
                        help="garments already bound by another tool: skip (default), overwrite, or "
                             "fail; ours are recomputed only when stale")
    parser.add_argument("--overwrite", dest="on_existing", action="store_const", const="overwrite",
                        help="alias for --on-existing overwrite")
    parser.add_argument("--force", action="store_true",
                        help="recompute garments we bound even when their inputs are unchanged")


def _variant_flags(parser):
    parser.add_argument("--variants", choices=SCOPES, default="all",
                        help="variant sets holding garments: bind every combination (all, the "
                             "default) or only the stage's own selection (selected)")
    parser.add_argument("--max-combinations", type=_positive_int, default=MAX_COMBINATIONS,
                        metavar="N", help="fail when the variant sets holding garments make more "
                                          f"combinations than this (default {MAX_COMBINATIONS})")


def _setting_flags(parser):
    settings = parser.add_argument_group("transfer settings (override defaults, below schema values)")
    for flag, field, kwargs in _SETTING_FLAGS:
        settings.add_argument(flag, dest=field, default=None, **kwargs)


def _batch_parser():
    from .batch.command import batch_parser

    return batch_parser(PROG, (_existing_flags, _variant_flags, _common_flags, _setting_flags))


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _apply_api_parser():
    parser = argparse.ArgumentParser(
        prog=f"{PROG} apply-api", description="Apply SkinTransferAPI to prims and author settings; "
        "saves the stage's root layer.")
    parser.add_argument("stage", help="stage file")
    parser.add_argument("prims", nargs="+", metavar="PRIM", help="prim paths")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="schema property value, e.g. maxAngle=45 (repeatable)")
    _common_flags(parser)
    return parser


def _common_flags(parser):
    parser.add_argument("--quiet", action="store_true", help="only errors on stderr")
    parser.add_argument("--debug", action="store_true", help="debug logging and tracebacks")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")


def _overrides(parser, args):
    """Settings given on the command line, validated now so bad values are usage errors."""
    given = {field: getattr(args, field) for _, field, _ in _SETTING_FLAGS
             if getattr(args, field) is not None}
    try:
        DEFAULT_SETTINGS.replace(**given)
    except SettingsError as exc:
        parser.error(str(exc))
    return given


def _values(parser, pairs):
    values = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep or not name:
            parser.error(f"--set expects NAME=VALUE, got {pair!r}")
        values[name.strip()] = value
    return values


def _fail(exc, args):
    if args.debug:
        log.exception("failed")
    print(f"{PROG}: error: {exc}", file=sys.stderr)
    return 1


def _run_transfer(args, overrides, progress):
    from .quality.report import summary_line
    from .usd.pipeline import transfer_stage

    report = None
    try:
        report = transfer_stage(args.stage, args.output, garments=args.garment, bodies=args.body,
                                on_existing=args.on_existing, dry_run=args.dry_run,
                                report=args.report, report_dir=args.report_dir,
                                quality=args.quality, truth=args.truth, cli_overrides=overrides,
                                variants=args.variants, max_combinations=args.max_combinations,
                                force=args.force)
    except SkinTransferError as exc:
        # One line on failure; per-garment details are in the JSON report.
        if progress is not None:
            progress.clear()
        return _fail(exc, args)
    _summaries(report, args, progress, summary_line)
    return 0 if report.ok else 1


def _summaries(report, args, progress, summary_line):
    if progress is not None:
        progress.clear()
    if report is None or args.quiet:
        return
    for garment in report.garments:
        print(f"{PROG}: {summary_line(garment)}", file=sys.stderr)
    if not report.garments:
        print(f"{PROG}: no garments found", file=sys.stderr)


def _run_apply_api(args, values):
    from .usd.schema_authoring import apply_api_to_file

    try:
        saved = apply_api_to_file(args.stage, args.prims, values)
    except SkinTransferError as exc:
        return _fail(exc, args)
    if not args.quiet:
        print(f"{PROG}: applied SkinTransferAPI to {len(args.prims)} prim(s); "
              f"{'saved' if saved else 'unchanged'} {args.stage}", file=sys.stderr)
    return 0


def _parse(argv):
    """(command, args, extra): the subcommand ('' for one stage), its arguments, its values."""
    command = argv[0] if argv and argv[0] in SUBCOMMANDS else ""
    parser = {"batch": _batch_parser, "apply-api": _apply_api_parser}.get(command, _transfer_parser)()
    args = parser.parse_args(argv[1:] if command else argv)
    if command == "apply-api":
        return command, args, _values(parser, args.set)
    if command == "batch":
        from .batch.command import parse_limits

        parse_limits(parser, args)
    return command, args, _overrides(parser, args)


def main(argv=None):
    """Run the command line; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        command, args, extra = _parse(argv)
    except SystemExit as exc:  # argparse: usage error (2) or --help/--version (0)
        return exc.code if isinstance(exc.code, int) else 2
    package = logging.getLogger(__package__)
    saved = (list(package.handlers), package.level, package.propagate)
    progress = configure_logging(PROG, __package__, args, per_garment=command == "")
    try:
        if command == "batch":
            from .batch.command import run_command

            return run_command(args, extra, PROG)
        with usd_diagnostics_logged():
            if command == "apply-api":
                return _run_apply_api(args, extra)
            return _run_transfer(args, extra, progress)
    except Exception as exc:  # noqa: BLE001 - the CLI promises one line, not a traceback
        if args.debug:
            raise
        print(f"{PROG}: error: internal error: {type(exc).__name__}: {exc} (rerun with --debug)",
              file=sys.stderr)
        return 1
    finally:
        # main() may run in-process (tests, other tools): leave logging as found.
        package.handlers[:] = saved[0]
        package.setLevel(saved[1])
        package.propagate = saved[2]


if __name__ == "__main__":
    sys.exit(main())
