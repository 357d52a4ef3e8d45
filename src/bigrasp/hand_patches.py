"""Hand-sized contact regions: what one hand covers around the point the map chose for it.

A hand does not touch a point, nor the whole salient region that K-means finds: it covers a patch
of surface around where it is placed. The contact set of a hand placed at an *anchor* point a is

    C(a) = { j : g(a, j) ≤ r_core }  ∪  { j : g(a, j) ≤ r_reach and l̂_j = the hand's label },

where g is the geodesic distance along the surface (shortest paths on the k-nearest-neighbour
graph of the point cloud, so a mug's handle is not joined to the body across the gap) and the
radii are in metres (``ContactConfig.core_radius_m``, ``reach_m``; converted with the object's
scale). The core holds every point near the anchor whatever its label: the hand covers that
surface whether or not BCPN marked it.

* r_core = 2 cm: the least surface a hand needs — a 4 cm disc holds the thumb pad and two
  opposing finger pads of an adult hand (pads about 2 cm wide);
* r_reach = 4 cm: the hand's own labelled points up to 4 cm away are under it too (an 8 cm patch,
  a palm's width, the span from fingertips to palm of a hand wrapped round a handle).

Both were chosen on the validation and training splits, never the test split
(``docs/contacts.md``). The set is grown from the map (the core disc holds every point near the
anchor), so it is hand-sized whenever the surface around the anchor is: :meth:`HandPatches.reach`
reports the geodesic radius a set spans, and inference reports a set spanning less than
``HAND_SIZED_SHARE`` of r_core (a loose scan piece, a part thinner than a finger) as a failure.

The *centre* of C(a) is what the physics-aware refinement balances in the default contact method
(``inference.contacts.method=patch``): refinement and output measure the same thing.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from bigrasp.contacts import Contacts
from bigrasp.errors import InputError
from bigrasp.physics import balance_distance

RIGHT, LEFT = 1, 2
HAND_SIZED_SHARE = 0.75   # a set spanning less than this share of r_core is not hand-sized


def knn_graph(points: np.ndarray, k: int) -> csr_matrix:
    """Symmetric k-nearest-neighbour graph with Euclidean edge lengths."""
    n = len(points)
    k = min(k, n - 1)
    dist, nb = cKDTree(points).query(points, k=k + 1)
    g = csr_matrix((dist[:, 1:].ravel(), (np.repeat(np.arange(n), k), nb[:, 1:].ravel())), shape=(n, n))
    return g.maximum(g.T).tocsr()


class HandPatches:
    """Contact sets C(a) and their centres for anchors on one object's point cloud.

    ``points`` (N, 3) in the normalised frame, ``labels`` (N,) in {0, 1, 2} (the sides the pair is
    chosen on), ``scale`` metres per normalised unit. Side ``RIGHT`` is the right hand (its own
    label 1, never a point labelled 2); the other hand (side ``LEFT``) owns label 2 and never takes
    a point labelled 1 — the paper's "not labelled right-hand" side. Sets are cached per anchor.
    """

    def __init__(self, points, labels, scale: float, *, core_radius_m: float, reach_m: float,
                 graph_k: int = 10):
        if not (np.isfinite(scale) and scale > 0):
            raise InputError("scale", f"hand patches need the object's size in metres, got {scale!r}")
        if not 0 < core_radius_m <= reach_m:
            raise InputError("inference.contacts", "need 0 < core_radius_m <= reach_m")
        self.points = np.asarray(points, np.float64)
        self.labels = np.asarray(labels).reshape(-1).astype(np.int64)
        if self.points.ndim != 2 or self.points.shape[1] != 3 or len(self.labels) != len(self.points):
            raise InputError("points", "points (N, 3) and labels (N,) must match")
        self.core = core_radius_m / scale
        self.reach_norm = reach_m / scale
        self.scale = float(scale)
        self.graph = knn_graph(self.points, graph_k)
        self._sets: dict[tuple[int, int], tuple[np.ndarray, float]] = {}

    def _members(self, anchor: int, side: int) -> tuple[np.ndarray, float]:
        key = (int(anchor), side)
        if key not in self._sets:
            g = dijkstra(self.graph, indices=int(anchor), limit=self.reach_norm)
            own, other = (RIGHT, LEFT) if side == RIGHT else (LEFT, RIGHT)
            lab = self.labels
            take = (g <= self.core) | ((g <= self.reach_norm) & (lab == own))
            take[int(anchor)] = True
            idx = np.flatnonzero(take)
            self._sets[key] = (idx, float(g[idx].max()) * self.scale)
        return self._sets[key]

    def members(self, anchor: int, side: int) -> np.ndarray:
        """Sorted point indices of C(anchor) for ``side``."""
        return self._members(anchor, side)[0]

    def reach(self, anchor: int, side: int) -> float:
        """Metres: the largest geodesic distance from the anchor to a point of its set."""
        return self._members(anchor, side)[1]

    def hand_sized(self, anchor: int, side: int) -> bool:
        return self.reach(anchor, side) >= HAND_SIZED_SHARE * self.core * self.scale

    def centres(self, anchors, side: int) -> np.ndarray:
        """(k, 3) centres of the sets of ``anchors`` (k,), in the normalised frame."""
        return np.stack([self.points[self.members(a, side)].mean(axis=0) for a in np.asarray(anchors).reshape(-1)])


def patch_contacts(patches: HandPatches, right_anchor: int, left_anchor: int) -> Contacts:
    """The two hands' contact sets around their anchors (the refined pair); a point both sets
    reach (anchors closer than two radii) goes to the nearer anchor. ``rest_idx``: every other point."""
    right = patches.members(right_anchor, RIGHT)
    left = patches.members(left_anchor, LEFT)
    both = np.intersect1d(right, left)
    if both.size:
        p = patches.points
        to_right = (np.linalg.norm(p[both] - p[right_anchor], axis=1)
                    <= np.linalg.norm(p[both] - p[left_anchor], axis=1))
        right = np.setdiff1d(right, both[~to_right])
        left = np.setdiff1d(left, both[to_right])
    rest = np.setdiff1d(np.arange(len(patches.points)), np.concatenate([left, right]))
    return Contacts(left_idx=left, right_idx=right, rest_idx=rest,
                    left_center=patches.points[left].mean(axis=0), right_center=patches.points[right].mean(axis=0))


def balanced_left_anchor(patches: HandPatches, b: np.ndarray, right_candidates: np.ndarray, w_r: float,
                         ) -> tuple[int, int] | None:
    """(right, left) anchors whose sets are balanced (Eq. 7 of their centres < ``w_r``) with the
    largest b[right] + b[left], the right anchor among ``right_candidates`` (right-labelled points)
    and the left anchor anywhere at least two core radii from it (the hands do not share surface),
    whatever its label; ``None`` when no such pair exists. Used when the refinement cannot balance
    the pair on BCPN's sides: human preference keeps the right hand, balance moves the left one."""
    p = patches.points
    right_candidates = np.asarray(right_candidates).reshape(-1)
    c_right = patches.centres(right_candidates, RIGHT)                      # (kr, 3)
    left = np.arange(len(p))
    c_left = patches.centres(left, LEFT)                                    # (N, 3)
    d = balance_distance(c_left[None, :, :], c_right[:, None, :])          # (kr, N)
    apart = np.linalg.norm(p[None, :, :] - p[right_candidates][:, None, :], axis=2) >= 2 * patches.core
    score = np.where((d < w_r) & apart, b[right_candidates][:, None] + b[None, :], -np.inf)
    if not np.isfinite(score).any():
        return None
    i, j = np.unravel_index(int(np.argmax(score)), score.shape)
    return int(right_candidates[i]), int(left[j])
