"""The state of one garment's solve: its welded mesh, the match, and the rows fixed so far.

:func:`.transfer.transfer_weights` builds one :class:`Solve` per garment, and
:mod:`.islands` anchors its unmatched pieces through it and has them solved.
"""

import logging
import time

import numpy as np
import scipy.sparse as sp

from ..errors import MeshError
from . import cleanup, contact, inpainting, layers, neighbourhood, shells, winding
from .matching import angle_ok, match
from .native import jit
from .rows import set_rows

log = logging.getLogger(__name__)


def announce_stage(name):
    """Announce a stage; front ends (the CLI's progress line) read the ``stage`` attribute."""
    log.info("%s", name, extra={"stage": name})


class Solve:
    """State of one garment's solve on the welded mesh (internal)."""

    def __init__(self, body, V, F, settings, max_distance, mask):
        announce_stage("closest point")
        started = time.perf_counter()
        F, self.F_oriented, normals = winding.one_sided_faces(V, F)
        self.V, self.F, self.settings, self.D = V, F, settings, max_distance
        # Points this close lie on the body: pulled, left unsmoothed, may be inner layers.
        self.contact_distance = settings.contact_width * max_distance
        self.timings = {}
        self.labels, self.count = cleanup.vertex_components(F, len(V))
        F, normals = self._drop_back_shells(F, normals)
        self.m = match(body, V, normals, max_distance, settings.max_angle, settings.allow_flipped_normals)
        self.flipped_pieces, normals = self._orient_pieces(normals, body)
        self.timings["closest_point"] = time.perf_counter() - started
        started = time.perf_counter()
        self.inner_layer = self._inner_layers(body, normals, mask)
        self.wraps_another_part = self._wrapping(body, normals)
        self.timings["inner_layers"] = time.perf_counter() - started
        self.masked = mask & self.m["matched"]
        self.known = self.m["matched"] & ~mask
        self.mask = mask
        self.fallback = np.zeros(len(V), dtype=bool)
        self.inpainted = np.zeros(len(V), dtype=bool)
        self.W = sp.diags(self.known.astype(np.float64)) @ self.m["weights"]
        self.reports = {}
        self.pending = []
        # Large meshes find the smoothing region beside the factorisation.
        self.regions = neighbourhood.SmoothingRegions(V, F, max_distance, jit.worth_it(len(F)))

    def _drop_back_shells(self, F, normals):
        """Leave back shells out of the solve; each of their points takes its front's weights at the end."""
        self.front_of = shells.front_points(self.V, normals, self.labels, self.count, self.D)
        back = self.front_of >= 0
        self.copied_back = np.zeros(len(self.V), dtype=bool)
        if not back.any():
            return F, normals
        keep = ~back[F[:, 0]]
        self.copied_back = shells.copied_backs(F[~keep], self.front_of, F[keep], self.labels, self.count)
        F, self.F_oriented = F[keep], self.F_oriented[keep]
        self.F = F
        # Whole pieces leave, so the others stay as they were: renumbered, not searched again.
        kept_piece = np.ones(self.count, dtype=bool)
        kept_piece[self.labels[back]] = False
        renumber = np.cumsum(kept_piece) - 1
        self.labels = np.where(back | (self.labels < 0), -1, renumber[np.maximum(self.labels, 0)])
        self.count = int(kept_piece.sum())
        return F, np.where(back[:, None], 0.0, normals)

    def _orient_pieces(self, normals, body):
        turn, turned = winding.inward_faces(self.V, self.F_oriented, normals, self.labels, self.count, self.m, body,
                                            self.D)
        if turned:
            # The faces turn with their normals: the inner layers' rays meet faces by how they face.
            self.F_oriented, normals, self.m["cos"] = winding.turned_faces(
                self.V, self.F_oriented, normals, self.m["cos"], turn, body)
            ok = angle_ok(self.m["cos"], normals, normals, self.settings.max_angle, self.settings.allow_flipped_normals)
            self.m["within_angle"] = ok
            self.m["matched"] = ok & self.m["within_distance"]
        return turned, normals

    def _inner_layers(self, body, normals, mask):
        # The inner layer of a garment with thickness faces the body: matched, not inpainted.
        inner = np.zeros(len(self.V), dtype=bool)
        if self.settings.inner_layers:
            inner[layers.inner_layer_points(self.V, self.F_oriented, normals, self.m, body, self.D,
                                            self.settings.max_angle, self.contact_distance)] = True
            inner &= ~mask  # the artist's inpaint mask wins
            self.m["within_angle"] = self.m["within_angle"] | inner
            self.m["matched"] = self.m["matched"] | inner
        return inner

    def _wrapping(self, body, normals):
        """(n,) bool: unmatched points within D facing away from the body, with another part behind them."""
        wrapping = np.zeros(len(self.V), dtype=bool)
        if self.settings.closest_prior > 0:  # only the pull asks
            m = self.m
            points = np.flatnonzero(~m["matched"] & m["within_distance"] & (m["cos"] < 0))
            wrapping[points] = layers.another_part_behind(self.V, normals, points, body, self.D)
        return wrapping

    def smoothing_strength(self):
        """(n,) blend factor of a sweep: none in contact, ramping in from ``contact_width`` × D to D."""
        ramp = contact.smoothing_ramp(self.m["sq_dist"], self.D, self.settings.contact_width)
        return self.settings.smooth_strength * ramp

    def _prior(self):
        """Pull toward the closest-point weights, (n,) strengths and (n,J) targets, or None."""
        mu = self.settings.closest_prior
        if mu <= 0:
            return None
        # m_i / D²: a pull per unit area, over the area D² the match reaches, on any mesh.
        # Points beyond the pull's reach bring no joints into the solve (each joint
        # costs a pass over the factor).
        share = contact.pull_weight(self.m["sq_dist"], self.m["within_angle"], self.D, self.settings.contact_width,
                                    self.settings.pull_reach)
        strength = mu * self.Q.mass / (self.D * self.D) * share
        strength[self.mask] = 0.0  # points the artist forced to be inpainted are never pulled to a copy
        # A sleeve's underside faces the torso with the arm behind it: pulled to the torso, it tears from the arm.
        strength[self.wraps_another_part] = 0.0
        return strength, self.m["weights"]

    def pieces(self):
        """Vertex ids of every piece, (count,) list of int arrays (:func:`.cleanup.piece_members`)."""
        return cleanup.piece_members(self.labels)

    def anchor(self, anchors, weights, policy_name, piece_id, gap=0.0):
        """Fix ``anchors`` to ``weights`` ((a,J) csr) and report the piece's policy."""
        self.fix(anchors, weights)
        self.reports[piece_id] = (policy_name, gap)

    def fix(self, anchors, weights):
        """Fix ``anchors`` to ``weights`` ((a,J) csr); written in one go by :meth:`flush`."""
        self.known[anchors] = True
        self.fallback[anchors] = True
        self.pending.append((anchors, weights))

    def flush(self):
        # One row replacement for all anchors: per-piece replacement is O(n) each.
        if self.pending:
            rows = np.concatenate([a for a, _ in self.pending])
            self.W = set_rows(self.W, rows, sp.vstack([w for _, w in self.pending]).tocsr())
            self.pending = []

    def inpainting_operator(self):
        """The garment's :class:`.inpainting.InpaintingOperator`, built on first use."""
        if not hasattr(self, "Q"):
            started = time.perf_counter()
            self.Q = inpainting.InpaintingOperator(self.V, self.F, self.settings.dirichlet_weight)
            self.timings["laplacian"] = self.timings.get("laplacian", 0.0) + time.perf_counter() - started
        return self.Q

    def solve(self, piece_ids):
        """Inpaint the unknown vertices of the given pieces."""
        self.flush()
        in_pieces = np.isin(self.labels, list(piece_ids)) if piece_ids else np.zeros(len(self.V), bool)
        unknown = in_pieces & ~self.known
        if not unknown.any():
            return
        if not hasattr(self, "Q"):
            announce_stage("inpainting")
        Q = self.inpainting_operator()
        self.regions.add(unknown)
        try:
            X = inpainting.inpaint(Q, self.W, unknown, self.settings.solver, self.timings, self._prior(),
                                   targets=self.m["weights"])
        except ArithmeticError as exc:  # a region's system is singular: only broken geometry does that
            raise MeshError(f"the inpainting system of {int(unknown.sum())} points cannot be solved ({exc}); "
                            "look for collapsed or overlapping faces") from exc
        rows = np.flatnonzero(unknown)
        self.W = set_rows(self.W, rows, X)
        self.known[rows] = True
        self.inpainted[rows] = True


__all__ = ["Solve", "announce_stage"]
