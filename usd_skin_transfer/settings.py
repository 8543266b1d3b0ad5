"""Every tunable of the transfer, in one frozen dataclass, plus numeric tolerances.

The CLI flags, the ``SkinTransferAPI`` schema properties and the Python API all
map onto :class:`TransferSettings`; nothing else holds a tunable.
"""

import dataclasses
import math

from .errors import SettingsError

# How islands (connected garment pieces) with no matched vertex are anchored.
ISLAND_POLICIES = ("auto", "relax", "nearest-part", "closest-point")
# How influences are cut down to ``max_influences`` per vertex.
PRUNE_MODES = ("smooth", "hard")
SOLVERS = ("auto", "cholmod", "scipy")


@dataclasses.dataclass(frozen=True)
class Tolerances:
    """Numeric floors and tolerances, kept in one place (cf. trimesh's ``tol``).

    All lengths are relative to the garment's bounding-box diagonal unless noted.
    """

    #: Points closer than this (× bbox diagonal) are treated as duplicates: a few float32
    #: ulps of a garment near its origin, so copies of one point that an exporter
    #: rounded apart are still one point (unwelded, each copy would take its own weights).
    merge: float = 2.0**-20
    #: ... and never farther apart than this share of the median edge, so a garment made
    #: large by a piece parked far away does not weld its fine detail together.
    merge_edges: float = 1e-3
    #: Triangles with area below this (× diagonal²) count as degenerate.
    degenerate_area: float = 1e-14
    #: Floor on Voronoi mass (× mean vertex area) so M⁻¹ stays finite.
    mass_floor: float = 1e-8
    #: A region's system that a float cannot factor (a fan of needles) is factored again
    #: with this share of its own diagonal added, as a spring (see ``core.inpainting``).
    factor_shift: float = 1e-10
    #: Edge lengths grow until every triangle's inequality holds with this slack
    #: (× the mean edge length): Sharp & Crane's intrinsic mollification, which
    #: keeps the Laplacian negative semi-definite on slivers and collapsed faces.
    mollify: float = 1e-5
    #: Influences below this are dropped before renormalising (faded in up to twice it).
    weight_floor: float = 0.01
    #: A vertex normal shorter than this fraction of its faces' summed normals is undefined.
    normal_cancellation: float = 1e-6
    #: Normals whose cosine is smaller than this are at a right angle: such a point
    #: votes for neither winding, whatever the rounding of a rotation leaves.
    right_angle: float = 1e-9
    #: Relative difference under which two distances count as a tie.
    tie: float = 1e-9
    #: |row sum − 1| allowed in a written binding.
    weight_sum: float = 1e-4
    #: How far UsdSkel's bind-pose skinning of a written binding may move a garment point
    #: (× the garment's diagonal, plus 10⁻⁶ in stage units) before the binding is refused.
    bind_pose: float = 1e-4
    #: On top of that, this much of the largest skinned coordinate (8 float32 ulps):
    #: UsdSkel skins in single precision, so a character far from its skeleton's
    #: origin comes back rounded by more than 10⁻⁴ of a small garment.
    skinning_rounding: float = 2.0**-20
    #: A piece with no match whose closest approach to the body exceeds this
    #: many D has nothing beneath it: it is bound rigidly (``detached``).
    detached_gap: float = 2.0
    #: Rays cast from a garment point start this far off it (× the ray's reach),
    #: so the point's own faces are not what they hit.
    ray_offset: float = 1e-3


TOLERANCES = Tolerances()


@dataclasses.dataclass(frozen=True)
class TransferSettings:
    """All tunables of one garment's transfer.

    Attributes
    ----------
    max_distance_ratio : float
        Matching distance D as a fraction of the garment's bounding-box diagonal.
    max_angle : float
        Largest angle in degrees between garment and body normals for a match.
    allow_flipped_normals : bool
        Also accept normals pointing the opposite way (|cos| test).
    inner_layers : bool
        Match the inner layer of a garment with thickness (a lined bodice, a
        closed hem) although its normals face the body: points within D whose
        normal opposes the body's within θ or that lie inside the body, with the
        garment's own outer layer behind them (see :mod:`.layers`).
    smooth_steps : int
        Jacobi smoothing sweeps over the seam between copied and inpainted
        weights (points within D of it, on both sides); 0 disables. Points in
        contact with the body (see ``contact_width``) are never smoothed.
    smooth_strength : float
        Blend factor of one sweep: w ← (1 − s)·w + s·mean(neighbours), at full
        strength from D off the body; it ramps in from ``contact_width`` × D.
    relax_reach : float
        After the sweeps, every weighted point is relaxed under the Dirichlet
        energy, held to its swept weights by a spring: blends narrower than
        ``relax_reach`` × D widen toward it (see :mod:`.core.relaxation`). This
        applies from D off the body. 0 (the default) skips the step; 1 is the
        value measured in docs/quality.md (less tearing on both halves, about
        1.5 × the time on a large garment).
    relax_contact_reach : float
        The same reach in contact (within ``contact_width`` × D), where the garment
        must keep following the body; in between, its inverse square is linear.

    max_influences : int
        Influences kept per vertex; 0 means the body's own maximum.
    prune : str
        ``"smooth"`` (threshold that fades weights out) or ``"hard"`` (top-K cut).
    dirichlet_weight : float
        λ in Q = −λL + L (M/A)⁻¹ L, M normalised by the garment's area A so the
        energy is unit-free. The Dirichlet term dominates at length scales above
        about √(A/λ): 300 means about 6 % of the garment's size. Measured on the
        cases in ``benchmarks/quality.py`` (docs/quality.md).
    closest_prior : float
        μ: a soft pull of every inpainted point within D of the body toward its
        closest-point weights, of strength μ·m_i/D² (m_i the vertex area, so it
        does not change with the mesh resolution, nor with λ: with λ = 300 the
        pull and the Dirichlet term balance at a length of D·√(λ/μ) = D/√3),
        fading with the distance d as exp(−(d / (w·D))²), shifted to reach zero
        at D. Points that fail only the angle test (shoe straps, a dress over the
        thighs) keep near the body's weights. Beyond D, see ``pull_reach``. 0 is the
        paper's pure inpainting. Measured in docs/quality.md.
    pull_reach : float
        How far beyond D the pull reaches, as a multiple of D, for points that pass
        the angle test: such a point at distance d is pulled as a point at
        d / ``pull_reach`` would be, so the pull fades to zero at ``pull_reach`` × D.
        A garment standing off the body farther than its own D (a looser shoe, hair)
        keeps near the body part beneath it. 1 stops the pull at D.
    contact_width : float
        w above, as a fraction of D: points within w·D of the body are in
        contact. The pull fades over that width, smoothing leaves them alone
        (it ramps in from w·D to D), and only they can be matched as inner layers.
    island_policy : str
        Fallback for garment pieces with no matched vertex; see ``ISLAND_POLICIES``.
    solver : str
        Sparse Cholesky backend: ``"auto"``, ``"cholmod"`` or ``"scipy"``.
    """

    max_distance_ratio: float = 0.05
    max_angle: float = 30.0
    allow_flipped_normals: bool = False
    inner_layers: bool = True
    smooth_steps: int = 5
    smooth_strength: float = 0.3
    relax_reach: float = 0.0
    relax_contact_reach: float = 0.1
    max_influences: int = 0
    prune: str = "smooth"
    dirichlet_weight: float = 300.0
    closest_prior: float = 900.0
    pull_reach: float = 2.0
    contact_width: float = 0.5
    island_policy: str = "auto"
    solver: str = "auto"

    def __post_init__(self):
        checks = (
            (self.max_distance_ratio > 0 and math.isfinite(self.max_distance_ratio),
             "max_distance_ratio must be a positive finite number"),
            (0 <= self.max_angle <= 180, "max_angle must be within [0, 180] degrees"),
            (self.smooth_steps >= 0, "smooth_steps must be >= 0"),
            (0 <= self.smooth_strength <= 1, "smooth_strength must be within [0, 1]"),
            (self.relax_reach >= 0 and math.isfinite(self.relax_reach), "relax_reach must be a finite number >= 0"),
            (0 < self.relax_contact_reach and (self.relax_reach == 0 or self.relax_contact_reach <= self.relax_reach),
             "relax_contact_reach must be > 0 and at most relax_reach"),
            (self.max_influences >= 0, "max_influences must be >= 0"),
            (self.prune in PRUNE_MODES, f"prune must be one of {PRUNE_MODES}"),
            (self.dirichlet_weight >= 0, "dirichlet_weight must be >= 0"),
            (self.closest_prior >= 0 and math.isfinite(self.closest_prior), "closest_prior must be >= 0"),
            (1 <= self.pull_reach and math.isfinite(self.pull_reach), "pull_reach must be a finite number >= 1"),
            (0 < self.contact_width < 1, "contact_width must be within (0, 1)"),
            (self.island_policy in ISLAND_POLICIES, f"island_policy must be one of {ISLAND_POLICIES}"),
            (self.solver in SOLVERS, f"solver must be one of {SOLVERS}"),
        )
        for ok, why in checks:
            if not ok:
                raise SettingsError(why)

    def replace(self, **changes):
        """Return a copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)


DEFAULT_SETTINGS = TransferSettings()
