"""Per-garment and per-stage reports: plain data, JSON-ready through ``to_dict``.

No pxr here: the pipeline fills these from numpy results so the CLI, the JSON
report and tests all read the same record.
"""

import dataclasses
import json

import numpy as np

#: Every status a garment can end in.
STATUSES = ("bound", "skipped", "excluded", "failed", "dry-run")
#: Statuses that count as success for the exit code.
OK_STATUSES = ("bound", "skipped", "excluded", "dry-run")


@dataclasses.dataclass
class GarmentReport:
    """What happened to one garment.

    Attributes
    ----------
    path : str
        Garment prim path.
    status : str
        One of ``STATUSES`` (``pending`` in a plan, for a garment that would be computed).
    layer : str or None
        Layer the binding was (or would be) written to.
    skeleton : str or None
        Bound skeleton path.
    reason : str
        Why skipped / excluded / failed; empty when bound.
    points : int
        Number of garment points.
    matched, inpainted, fallback : int
        How each point got its weights.
    rejected_distance, rejected_angle, masked : int
        Why points were not matched.
    inner_layer : int
        Matched points that face the body as a garment's inner layer (counted in
        ``matched``, not in ``rejected_angle``).
    back_shell : int
        Points of a double-sided garment's back shell, which took its front's weights
        (counted in none of ``matched``, ``inpainted`` and ``fallback``).
    islands : list of dict
        One dict per connected piece (index, n_vertices, n_matched, policy).
    influences : int
        Influences per point authored (K).
    timings : dict
        Stage name -> seconds.
    settings : dict
        Setting name -> value used.
    sources : dict
        Setting name -> where it came from (default, cli, inherited:<path>, prim).
    quality : dict or None
        Quality metrics, when requested.
    verification : list of str
        Verification findings on this garment (empty = clean).
    variants : list of dict
        The variant selections the garment is defined in, outermost first
        (``prim``, ``set``, ``variant``); empty outside variant sets. Its binding
        lives inside them; :func:`selection_label` names them.
    digest : str
        Digest of the inputs its binding was computed from (see ``usd.provenance``).
    freshness : str
        For a garment we compute or skip on a rerun: ``new`` (not bound before),
        ``stale`` (bound by us from other inputs), ``up-to-date``, ``forced``,
        ``foreign`` (bound by another tool) or ``overwrite``; empty otherwise.
    picture : str or None
        File name of its picture in the report directory.
    """

    path: str
    status: str
    layer: object = None
    skeleton: object = None
    reason: str = ""
    points: int = 0
    matched: int = 0
    inpainted: int = 0
    fallback: int = 0
    rejected_distance: int = 0
    rejected_angle: int = 0
    masked: int = 0
    inner_layer: int = 0
    back_shell: int = 0
    islands: list = dataclasses.field(default_factory=list)
    influences: int = 0
    timings: dict = dataclasses.field(default_factory=dict)
    settings: dict = dataclasses.field(default_factory=dict)
    sources: dict = dataclasses.field(default_factory=dict)
    quality: object = None
    verification: list = dataclasses.field(default_factory=list)
    variants: list = dataclasses.field(default_factory=list)
    digest: str = ""
    freshness: str = ""
    picture: object = None

    def to_dict(self):
        """JSON-ready dict (numpy scalars converted)."""
        return _jsonable(dataclasses.asdict(self))

    @classmethod
    def from_transfer(cls, path, skeleton, transfer, settings, sources, seconds):
        """A ``bound`` report from a ``TransferResult``.

        Parameters
        ----------
        path, skeleton : str
        transfer : TransferResult
            Its (n,) bool masks are counted.
        settings : TransferSettings
        sources : dict
            Field name -> source.
        seconds : float
            Wall time of the transfer, kept as ``timings["total"]`` unless given.
        """
        def count(mask):
            return int(np.count_nonzero(mask))

        timings = {k: float(v) for k, v in transfer.timings.items()}
        timings.setdefault("total", float(seconds))
        return cls(path, "bound", skeleton=skeleton, points=len(transfer.matched),
                   matched=count(transfer.matched), inpainted=count(transfer.inpainted),
                   fallback=count(transfer.fallback),
                   rejected_distance=count(transfer.rejected_distance),
                   rejected_angle=count(transfer.rejected_angle), masked=count(transfer.masked),
                   inner_layer=count(transfer.inner_layer), back_shell=count(transfer.back_shell),
                   islands=[_island(i) for i in transfer.islands],
                   influences=int(transfer.max_influences), timings=timings,
                   settings=dataclasses.asdict(settings), sources=dict(sources))


@dataclasses.dataclass
class StageReport:
    """What happened to one stage.

    Attributes
    ----------
    stage : str
        Input stage path.
    output : str or None
        Overlay path, or None for in-place.
    mode : str
        ``in-place`` or ``overlay``.
    dry_run : bool
    garments : list of GarmentReport
    written : list of str
        Files actually replaced on disk.
    version : str
        Tool version.
    selections : list of list of dict
        Every combination of the variant sets holding garments the run composed
        (each as ``prim``, ``set``, ``variant`` dicts); ``[[]]`` when none.
    """

    stage: str
    output: object = None
    mode: str = "in-place"
    dry_run: bool = False
    garments: list = dataclasses.field(default_factory=list)
    written: list = dataclasses.field(default_factory=list)
    version: str = ""
    selections: list = dataclasses.field(default_factory=list)

    @property
    def ok(self):
        """True when every garment is bound or was left alone on purpose."""
        return all(g.status in OK_STATUSES for g in self.garments)

    def counts(self):
        """Status -> number of garments."""
        return {s: sum(g.status == s for g in self.garments) for s in STATUSES}

    def to_dict(self):
        """JSON-ready dict."""
        data = dataclasses.asdict(self)
        data["garments"] = [g.to_dict() for g in self.garments]
        data["counts"] = self.counts()
        data["ok"] = self.ok
        return _jsonable(data)

    def write_json(self, path):
        """Write :meth:`to_dict` as indented JSON to ``path``."""
        with open(path, "w", encoding="utf-8") as handle:
            json.dump(self.to_dict(), handle, indent=2, sort_keys=True)
            handle.write("\n")


def summary_line(garment):
    """One human line about ``garment`` for stderr.

    Parameters
    ----------
    garment : GarmentReport

    Returns
    -------
    str
    """
    label = selection_label(garment.variants)
    head = f"{garment.status:8s} <{garment.path}>" + (f" {label}" if label else "")
    if garment.status in ("bound", "dry-run"):
        # "total" already holds the stages; summing it with them counted the time twice.
        seconds = garment.timings.get("total", sum(garment.timings.values()))
        layered = f" ({garment.inner_layer} as inner layers)" if garment.inner_layer else ""
        why = f" ({garment.reason})" if garment.reason else ""
        back = f", {garment.back_shell} on back shells" if garment.back_shell else ""
        return (f"{head}: {garment.points} points, {garment.matched} matched{layered}, "
                f"{garment.inpainted} inpainted, {garment.fallback} fallback{back}, "
                f"K={garment.influences}, {seconds:.2f}s{why}")
    return f"{head}: {garment.reason}" if garment.reason else head


def selection_label(choices):
    """``{outfit=formal, coat=open}``; a set name used on two prims is prefixed by its prim.

    Parameters
    ----------
    choices : sequence of dict
        ``prim``, ``set``, ``variant`` each, outermost first.

    Returns
    -------
    str
        Empty for no choices.
    """
    if not choices:
        return ""
    names = [c["set"] for c in choices]
    parts = [f"{c['prim']}:{c['set']}={c['variant']}" if names.count(c["set"]) > 1
             else f"{c['set']}={c['variant']}" for c in choices]
    return "{" + ", ".join(parts) + "}"


def _island(island):
    # IslandReport is a dataclass; accept namedtuples and dicts too.
    if dataclasses.is_dataclass(island):
        return dataclasses.asdict(island)
    return dict(island._asdict()) if hasattr(island, "_asdict") else dict(island)


def _jsonable(value):
    # json.dumps rejects numpy scalars/arrays and tuples are fine but lists are canonical.
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
