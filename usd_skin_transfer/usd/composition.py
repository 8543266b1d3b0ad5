"""Composition that lost part of the stage: a missing asset, an unresolved arc.

USD composes around a reference it cannot open, a sublayer it cannot find or an
arc to a prim that is not there, and only warns: the garments (or the body) they
held are simply not on the stage, and a build that binds the rest would ship a
character without its shirt. Such a stage is refused, naming the prim whose arc
failed (``</>`` for the root layer's sublayers), before anything is computed.
"""

from pxr import Pcp

from ..errors import InputError, prim_message

#: Errors after which prims the stage should hold may be missing. Others (a muted
#: layer, an attribute's type differing between layers) leave every prim in place.
LOST_CONTENT = frozenset({
    Pcp.ErrorType_InvalidAssetPath, Pcp.ErrorType_InvalidSublayerPath,
    Pcp.ErrorType_UnresolvedPrimPath, Pcp.ErrorType_InvalidPrimPath,
    Pcp.ErrorType_ArcCycle, Pcp.ErrorType_SublayerCycle, Pcp.ErrorType_VariableExpressionError,
})


def lost_content(stage):
    """Messages ``"<path>: ..."`` for every composition error that may have dropped prims.

    Parameters
    ----------
    stage : Usd.Stage

    Returns
    -------
    list of str
    """
    return [prim_message(str(error.rootSite.path), f"composition failed: {_text(error)}")
            for error in stage.GetCompositionErrors() if error.errorType in LOST_CONTENT]


def _text(error):
    # USD's sentence, without the "skipping" that says it went on regardless.
    return str(error).strip().removesuffix(".").removesuffix("; skipping")


def check_composed(stage):
    """Raise ``InputError`` (the first problem, and how many more) if :func:`lost_content` finds any.

    Parameters
    ----------
    stage : Usd.Stage
    """
    problems = lost_content(stage)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise InputError(f"{problems[0]}{more}; nothing was written")
