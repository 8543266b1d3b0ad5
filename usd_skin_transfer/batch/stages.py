"""The stages of a batch: paths given on the command line, expanded and mapped.

A file given by name is a stage. A directory means the stage files below it:
every ``.usda``, ``.usdc`` and ``.usd`` file in it and its subfolders, except

* hidden files and folders (names starting with ``.``, such as our temp files),
* the batch's own output and report folders when they lie inside it,
* files another file found there composes (a sublayer, a referenced or
  payloaded asset, a variant's layer): those are parts of a stage, not stages.

So a wardrobe folder of characters, each a root layer with its garment and body
layers beside it, yields one stage per character. Packages (``.usdz``) are
read-only and are only taken when named.

With ``--output-dir DIR`` each stage's overlay goes to ``DIR/<its path relative
to the common folder of all stages>``, with the same file name; with
``--report-dir DIR`` its pictures and ``report.json`` go to a folder of its own
there, mapped the same way. :class:`StageOptions` is what every stage is run with.
"""

import dataclasses
import os

from ..usd.combinations import MAX_COMBINATIONS
from ..usd.stage_files import STAGE_EXTENSIONS, composed_files
from .limits import StageLimits

#: Extensions a directory scan picks up (packages only when named).
SCANNED_EXTENSIONS = tuple(e for e in STAGE_EXTENSIONS if e != ".usdz")


@dataclasses.dataclass(frozen=True)
class StageSpec:
    """One stage of the batch.

    Attributes
    ----------
    given : str
        The path as the user gave it (a directory's stages: the directory as
        given joined with the stage's path inside it).
    path : str
        Absolute path.
    output : str or None
        Overlay to write, or None to edit in place.
    report_dir : str or None
        Folder for the stage's pictures and ``report.json``.
    relative : str
        Path relative to the common folder of all stages (``/``-separated).
    """

    given: str
    path: str
    output: object = None
    report_dir: object = None
    relative: str = ""


@dataclasses.dataclass(frozen=True)
class StageOptions:
    """What every stage of a batch is run with: ``transfer_stage``'s arguments and the limits."""

    settings: object = None
    overrides: dict = dataclasses.field(default_factory=dict)
    on_existing: str = "skip"
    force: bool = False
    dry_run: bool = False
    quality: bool = False
    variants: str = "all"
    max_combinations: int = MAX_COMBINATIONS
    limits: StageLimits = StageLimits()
    debug: bool = False


def _hidden(name):
    return name.startswith(".")


def _inside(path, folders):
    return any(os.path.commonpath([path, f]) == f for f in folders)


def _scan(directory, skip):
    """Candidate stage files below ``directory`` (absolute paths, sorted)."""
    found = []
    for root, dirs, files in os.walk(directory):
        dirs[:] = sorted(d for d in dirs if not _hidden(d)
                         and not _inside(os.path.join(root, d), skip))
        found += [os.path.join(root, f) for f in sorted(files)
                  if not _hidden(f) and os.path.splitext(f)[1].lower() in SCANNED_EXTENSIONS]
    return found


def _roots(candidates):
    """The candidates no other candidate composes."""
    used = set()
    for path in candidates:
        used |= composed_files(path) - {path}
    return [p for p in candidates if p not in used]


def _expand(given, skip):
    """(given, absolute path) pairs for one command-line argument."""
    absolute = os.path.abspath(given)
    if not os.path.isdir(absolute):
        return [(given, absolute)]
    stages = _roots(_scan(absolute, skip))
    return [(os.path.join(given, os.path.relpath(p, absolute)), p) for p in stages]


def _overlay_name(relative):
    """The overlay's path under ``--output-dir``: the stage's own, but a package's
    (``.usdz``, which cannot be written) as a crate layer beside it."""
    stem, ext = os.path.splitext(relative)
    return stem + ".usdc" if ext.lower() == ".usdz" else relative


def _folder_for(relative):
    """A stage's own folder name under the report directory: ``a/char.usda`` -> ``a/char_usda``."""
    head, name = os.path.split(relative)
    stem, ext = os.path.splitext(name)
    return os.path.join(head, f"{stem}_{ext.lstrip('.')}" if ext else stem)


def find_stages(paths, output_dir=None, report_dir=None):
    """The stages named by ``paths``, in the order given, each once.

    Parameters
    ----------
    paths : sequence of str
        Stage files and directories (see the module docstring).
    output_dir, report_dir : str, optional

    Returns
    -------
    list of StageSpec
        A path that does not exist is kept: its task reports it missing.
    """
    skip = [os.path.abspath(d) for d in (output_dir, report_dir) if d]
    pairs, seen = [], set()
    for given in paths:
        for shown, absolute in _expand(os.fspath(given), skip):
            # A link and its target (hero_latest -> hero_v003) are one stage: run twice,
            # they would write the same files at once.
            if os.path.realpath(absolute) not in seen:
                seen.add(os.path.realpath(absolute))
                pairs.append((shown, absolute))
    if not pairs:
        return []
    common = os.path.commonpath([os.path.dirname(p) for _, p in pairs])
    stages = []
    for shown, absolute in pairs:
        relative = os.path.relpath(absolute, common)
        stages.append(StageSpec(
            shown, absolute,
            output=os.path.join(os.path.abspath(output_dir), _overlay_name(relative)) if output_dir else None,
            report_dir=(os.path.join(os.path.abspath(report_dir), _folder_for(relative))
                        if report_dir else None),
            relative=relative.replace(os.sep, "/")))
    return stages
