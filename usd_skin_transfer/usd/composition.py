"""Composition that lost part of the stage: a missing asset, an unresolved arc.

USD composes around a reference it cannot open, a sublayer it cannot find or an
arc to a prim that is not there, and only warns: the garments (or the body) they
held are simply not on the stage, and a build that binds the rest would ship a
character without its shirt. Such a stage is refused, naming the prim whose arc
failed (``</>`` for the root layer's sublayers), before anything is computed; a
failure outside every character (a set's missing prop) is a warning.
"""

import logging

from pxr import Pcp, UsdSkel

from ..errors import InputError, prim_message

log = logging.getLogger(__name__)

#: Errors after which prims the stage should hold may be missing. Others (a muted
#: layer, an attribute's type differing between layers) leave every prim in place.
LOST_CONTENT = frozenset({
    Pcp.ErrorType_InvalidAssetPath, Pcp.ErrorType_InvalidSublayerPath,
    Pcp.ErrorType_UnresolvedPrimPath, Pcp.ErrorType_InvalidPrimPath,
    Pcp.ErrorType_ArcCycle, Pcp.ErrorType_SublayerCycle, Pcp.ErrorType_VariableExpressionError,
})


def lost_content(stage):
    """Composition errors that may have dropped prims, as ``(site path, message)``.

    Parameters
    ----------
    stage : Usd.Stage

    Returns
    -------
    list of (Sdf.Path, str)
        The message is ``"<path>: composition failed: ..."``.
    """
    return [(error.rootSite.path, prim_message(str(error.rootSite.path), f"composition failed: {_text(error)}"))
            for error in stage.GetCompositionErrors() if error.errorType in LOST_CONTENT]


def _near_a_character(site, roots):
    """Whether what failed there may hold a character's prims: a root layer's sublayer, a
    SkelRoot, a prim inside or above one, or anything when no character composed."""
    return (site.IsAbsoluteRootPath() or not roots
            or any(site.HasPrefix(root) or root.HasPrefix(site) for root in roots))


def _text(error):
    # USD's sentence, without the "skipping" that says it went on regardless.
    return str(error).strip().removesuffix(".").removesuffix("; skipping")


def check_composed(stage):
    """Raise ``InputError`` (the first problem, and how many more) if :func:`lost_content` finds any.

    Parameters
    ----------
    stage : Usd.Stage
    """
    lost = lost_content(stage)
    if not lost:
        return
    roots = [prim.GetPath() for prim in stage.Traverse() if prim.IsA(UsdSkel.Root)]
    problems = []
    for site, message in lost:
        if _near_a_character(site, roots):
            problems.append(message)
        else:  # a set's missing prop leaves every character whole
            log.warning("%s", message)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise InputError(f"{problems[0]}{more}; nothing was written")
