"""Jobs under every variant combination: discover and compute once per garment and selection.

For each combination of :mod:`.combinations` the stage is composed under it,
discovered, and every garment not met before (a garment is met again when it has
the same path and the same :func:`.variants.variant_chain`) is computed by
:func:`.jobs.compute_jobs`. A garment met again must compose as it did the first
time (points, topology, placement, body): its binding has one place, inside the
variants that define it, and would be wrong under the other selection otherwise.
Nothing is written here.
"""

import dataclasses
import hashlib

import numpy as np
from pxr import Sdf, UsdGeom

from ..errors import AuthoringError, DiscoveryError, SkinTransferError, prim_message
from ..quality.report import selection_label
from . import discovery, variants
from .bind_pose import bind_time, placement_time
from .composition import check_composed
from .jobs import compute_jobs


@dataclasses.dataclass
class Run:
    """One variant combination of a stage.

    Attributes
    ----------
    selection : dict
        ``(prim path, set name) -> variant`` to compose the stage under.
    jobs : list of Job
        Garments first met under it, to author while it is composed.
    garments : dict
        Garment path -> skeleton path of every job composed under it (verified there).
    chains : dict
        Garment path -> its :func:`.variants.variant_chain` under it.
    layers : list of Sdf.Layer
        The layers composed under it, held so that a layer only this combination
        uses (a payload inside a variant) keeps its in-memory edits when the stage
        is composed under another one.
    """

    selection: dict
    jobs: list = dataclasses.field(default_factory=list)
    garments: dict = dataclasses.field(default_factory=dict)
    chains: dict = dataclasses.field(default_factory=dict)
    layers: list = dataclasses.field(default_factory=list)

    @property
    def label(self):
        """The combination as ``{outfit=formal, coat=open}`` (empty for the stage's own)."""
        return selection_label([variants.Choice(p, s, v).to_dict()
                                for (p, s), v in self.selection.items()])


def labelled(exc, label):
    """``exc`` again, its message naming the selection after the prim (``<path> {a=b}: ...``)."""
    text = str(exc)
    if not label:
        return exc
    if text.startswith("<") and ">: " in text:
        head, rest = text.split(">: ", 1)
        text = f"{head}> {label}: {rest}"
    else:
        text = f"{text} (under {label})"
    named = type(exc)(text)
    named.__cause__ = exc
    return named


def _held(stage):
    """Strong references to the layers composed now (``GetUsedLayers`` gives weak ones)."""
    session = stage.GetSessionLayer()
    return [Sdf.Layer.FindOrOpen(layer.identifier) for layer in stage.GetUsedLayers()
            if layer != session]


def _existing(stage, paths):
    """The named prims that exist under the current composition (None: no narrowing)."""
    if paths is None:
        return None
    return [p for p in paths if stage.GetPrimAtPath(p)]


def _normalised(paths):
    if paths is None:
        return None
    if isinstance(paths, (str, Sdf.Path)):
        paths = [paths]
    return [str(Sdf.Path(str(p))) for p in paths]


def _array_bytes(value):
    return b"" if value is None else np.asarray(value).tobytes()


def fingerprint(stage, garment, plan):
    """Digest of what a garment's binding depends on: its mesh, placement and bodies.

    Parameters
    ----------
    stage : Usd.Stage
    garment : discovery.GarmentDescriptor
    plan : discovery.CharacterPlan

    Returns
    -------
    str
        Hex digest; equal when the garment composes the same.
    """
    prim = stage.GetPrimAtPath(garment.path)
    mesh = UsdGeom.Mesh(prim)
    cache = UsdGeom.XformCache(placement_time(prim))
    placement = (cache.GetLocalToWorldTransform(prim)
                 * cache.GetLocalToWorldTransform(stage.GetPrimAtPath(plan.skeleton)).GetInverse())
    time = bind_time(mesh.GetPointsAttr())
    digest = hashlib.sha1()
    for value in (mesh.GetPointsAttr().Get(time), mesh.GetFaceVertexCountsAttr().Get(time),
                  mesh.GetFaceVertexIndicesAttr().Get(time)):
        digest.update(_array_bytes(value))
    digest.update(np.round(np.asarray(placement), 9).tobytes())
    for body in plan.bodies:
        digest.update(repr(variants.variant_chain(stage.GetPrimAtPath(body))).encode())
    return digest.hexdigest()


class _Seen:
    """Garments met so far: (path, chain) -> (fingerprint, run label, skeleton or None)."""

    def __init__(self):
        self.entries = {}

    def split(self, stage, plan, run, failures):
        """The plan's garments not met before; the others, if bound, are verified in ``run`` too."""
        fresh = []
        for garment in plan.garments:
            chain = variants.variant_chain(stage.GetPrimAtPath(garment.path))
            run.chains[garment.path] = chain
            key, mark = (garment.path, chain), fingerprint(stage, garment, plan)
            if key not in self.entries:
                self.entries[key] = [mark, run.label, None]
                fresh.append(garment)
                continue
            first, label, skeleton = self.entries[key]
            if first != mark and skeleton is not None:
                home = selection_label([c.to_dict() for c in chain]) or "outside every variant"
                failures.append(AuthoringError(prim_message(garment.path, (
                    f"composes differently under {label or 'the stage selection'} and under "
                    f"{run.label} (points, placement or body), but its binding has one place, "
                    f"where it is defined ({home}); define it inside the variants that change it"))))
            elif skeleton is not None:
                run.garments[garment.path] = skeleton
        return dataclasses.replace(plan, garments=tuple(fresh))

    def bound(self, job, run):
        """Record that ``job`` will be authored (verified in every run that composes it)."""
        key = (job.binding.path, run.chains[job.binding.path])
        self.entries[key][2] = job.binding.skeleton
        run.garments[job.binding.path] = job.binding.skeleton


def compute_runs(stage, selections, result, options, *, garments=None, bodies=None):
    """Every garment's job under every combination, nothing written.

    Parameters
    ----------
    stage : Usd.Stage
    selections : list of dict
        From :func:`.combinations.combinations`.
    result : StageReport
        Receives one GarmentReport per garment and selection.
    options : dict
        As :func:`.jobs.compute_jobs` takes them.
    garments, bodies : iterable of str, optional
        Prim paths narrowing discovery; each must exist under some combination.

    Returns
    -------
    list of Run
        One per combination, in order.

    Raises
    ------
    SkinTransferError
        The first failure (its message names the selection), after every
        combination was computed and reported.
    """
    garments, bodies = _normalised(garments), _normalised(bodies)
    options = dict(options, surfaces={})
    runs, failures, seen, named = [], [], _Seen(), set()
    for selection in selections:
        run = Run(dict(selection))
        runs.append(run)
        variants.apply_selection(stage, selection)
        run.layers = _held(stage)
        narrowed = _existing(stage, garments), _existing(stage, bodies)
        named.update(p for group in narrowed if group for p in group)
        before = len(failures)
        try:
            check_composed(stage)  # a variant may reference what is missing
            plans = discovery.discover(stage, garments=narrowed[0], bodies=narrowed[1])
            plans = [seen.split(stage, plan, run, failures) for plan in plans]
            run.jobs = compute_jobs(stage, [p for p in plans if p.garments], result, options)
        except SkinTransferError as exc:
            failures.append(exc)
        failures[before:] = [labelled(e, _label_for(e, run)) for e in failures[before:]]
        for job in run.jobs:
            seen.bound(job, run)
    _check_named(garments, bodies, named, selections)
    if failures:
        raise failures[0]
    return runs


def _label_for(exc, run):
    """The selection to name in ``exc``: its garment's own variants, else the combination."""
    text = str(exc)
    path = text[1:text.index(">")] if text.startswith("<") and ">" in text else None
    if path in run.chains:
        return selection_label([c.to_dict() for c in run.chains[path]])
    return run.label


def _check_named(garments, bodies, named, selections):
    for what, paths in (("garment", garments), ("body", bodies)):
        for path in paths or ():
            if path not in named:
                where = "under any variant selection" if len(selections) > 1 else "on the stage"
                raise DiscoveryError(prim_message(path, f"{what} prim does not exist {where}"))
