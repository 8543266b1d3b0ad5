"""Ablations for the benchmarks: our settings changed, a core constant patched, another Laplacian.

Only what an experiment on the defaults needs; the product itself takes its settings
from ``TransferSettings`` and its CLI.
"""

import dataclasses
import importlib

from usd_skin_transfer import TransferSettings


def add_arguments(parser):
    """The ablation flags on an ``argparse`` parser."""
    parser.add_argument("--set", action="append", metavar="FIELD=VALUE",
                        help="a TransferSettings field for ours (repeatable)")
    parser.add_argument("--laplacian", choices=("ours", "robust-laplacian"), default="ours",
                        help="the Laplacian our transfer uses (robust-laplacian: the PyPI package)")
    parser.add_argument("--patch", action="append", metavar="MODULE.NAME=VALUE",
                        help="ablations only: set a constant of a usd_skin_transfer.core module, e.g. "
                             "islands.TOLERANCES.detached_gap=inf")


def apply_patches(args):
    """Patch the core constants of ``--patch`` and swap in ``--laplacian``, before any transfer."""
    for text in args.patch or ():
        patch_constant(text)
    if args.laplacian == "robust-laplacian":
        from _robust_laplacian import use_robust_laplacian
        use_robust_laplacian()


def parse_settings(assignments):
    """``TransferSettings`` from ``field=value`` strings (values typed like the defaults)."""
    changes = {}
    for text in assignments or ():
        field, _, value = text.partition("=")
        default = getattr(TransferSettings(), field)
        changes[field] = (value.lower() in ("1", "true", "yes")) if isinstance(default, bool) else type(default)(value)
    return TransferSettings(**changes)


def patch_constant(text):
    """Set ``module.NAME`` (or a field of a frozen dataclass, ``module.NAME.field``) of the core."""
    target, _, value = text.partition("=")
    module_name, name, *field = target.split(".")
    module = importlib.import_module(f"usd_skin_transfer.core.{module_name}")
    if field:
        setattr(module, name, dataclasses.replace(getattr(module, name), **{field[0]: float(value)}))
    else:
        setattr(module, name, type(getattr(module, name))(value))
