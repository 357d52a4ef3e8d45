"""Initial hand poses for the optimiser (batched).

GraspIt! seeds ContactGrasp with planner grasps (paper Sec. 3.5); here the seeds are sampled
directly: the palm faces the contact region along its outward normal (within a cone), a few cm off
the surface, with a random roll about that normal and slightly flexed fingers.
"""
from __future__ import annotations

import numpy as np

from bigrasp.grasp.hand_terms import rest_candidates
from bigrasp.hands.model import HandModel, flexion_mask


def contact_frame(targets: np.ndarray, points: np.ndarray, normals: np.ndarray,
                  com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid (3,) of the targets and the region's outward unit normal (3,).

    The normal is the mean outward normal of the surface samples nearest to the targets; where those
    cancel (targets wrapped around a thin part), the direction from the centre of mass is used."""
    centroid = targets.mean(axis=0)
    nearest = np.argmin(((targets[:, None] - points[None]) ** 2).sum(-1), axis=1)
    n = normals[nearest].mean(axis=0)
    if np.linalg.norm(n) < 0.3:
        n = centroid - com
    if np.linalg.norm(n) < 1e-9:
        n = np.array([0.0, 0.0, 1.0])
    return centroid, n / np.linalg.norm(n)


def _perpendicular(n: np.ndarray) -> np.ndarray:
    """(B, 3) unit vectors perpendicular to the rows of n."""
    ref = np.where(np.abs(n[:, 2:3]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    t = np.cross(n, ref)
    return t / np.linalg.norm(t, axis=1, keepdims=True)


def _cone_directions(n: np.ndarray, count: int, cone_rad: float, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) unit directions within ``cone_rad`` of n."""
    t1 = _perpendicular(n[None])[0]
    t2 = np.cross(n, t1)
    ang = cone_rad * np.sqrt(rng.uniform(0, 1, count))
    phi = rng.uniform(0, 2 * np.pi, count)
    d = (np.cos(ang)[:, None] * n + np.sin(ang)[:, None] * (np.cos(phi)[:, None] * t1 + np.sin(phi)[:, None] * t2))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def palm_rotations(directions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(B, 3, 3) base rotations whose palm normal (+z) is -direction, with a uniform random roll."""
    z = -directions
    t1 = _perpendicular(z)
    t2 = np.cross(z, t1)
    roll = rng.uniform(0, 2 * np.pi, len(z))[:, None]
    x = np.cos(roll) * t1 + np.sin(roll) * t2
    return np.stack([x, np.cross(z, x), z], axis=2)


def pinch_pad_masks(model: HandModel) -> tuple[np.ndarray, np.ndarray]:
    """(M,) bool masks of the thumb's distal pad and of the index and middle distal pads (the two
    sides of a pinch, as ``energy.pinch_energy`` draws them)."""
    names = [c.name for c in model.contact_candidates]
    pad = np.array([n.endswith("distal_pad") for n in names])
    thumb = pad & np.array(["thumb" in n for n in names])
    fingers = pad & np.array([("_index_" in n or "_middle_" in n) for n in names])
    return thumb, fingers


def pinch_rotations(directions: np.ndarray, axis: np.ndarray, span: np.ndarray, rng: np.random.Generator,
                    jitter_deg: float = 15.0) -> np.ndarray:
    """(B, 3, 3) base rotations whose palm normal (+z) is -direction and whose roll about it turns
    the hand's thumb-to-fingers direction (``span``, palm frame) onto the pinch ``axis`` (world,
    from the thumb's face to the fingers'), jittered by up to ``jitter_deg``: a seed from above then
    starts with the thumb on its own side of a part lying flat, which a uniform roll gives only
    about half the seeds (and a thumb on the wrong side cannot cross a part 1 cm wide)."""
    z = -directions
    u = np.asarray(axis, float)[None] - (z @ np.asarray(axis, float))[:, None] * z
    bad = np.linalg.norm(u, axis=1) < 1e-9               # axis along the approach: any roll
    u[bad] = _perpendicular(z[bad]) if bad.any() else u[bad]
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(z, u)
    theta = np.arctan2(-span[1], span[0]) + np.deg2rad(jitter_deg) * rng.uniform(-1, 1, len(z))
    x = np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * w
    return np.stack([x, np.cross(z, x), z], axis=2)


def bar_axis(targets: np.ndarray, elongation: float = 2.0) -> np.ndarray:
    """The long axis (3,) of the target region where it is a bar (its largest spread at least
    ``elongation`` times the next: a handle, a rim's arc), else the vertical (a patch on an upright
    body, which a hand wraps around horizontally)."""
    c = np.asarray(targets, float) - np.mean(targets, axis=0)
    w, v = np.linalg.eigh(c.T @ c / max(len(c), 1))
    if w[2] > (elongation ** 2) * max(w[1], 1e-12):
        return v[:, 2] / np.linalg.norm(v[:, 2])
    return np.array([0.0, 0.0, 1.0])


def bar_rotations(n: np.ndarray, axis: np.ndarray, count: int, rng: np.random.Generator,
                  jitter_deg: float = 15.0) -> np.ndarray:
    """(count, 3, 3) base rotations that lay the palm across a bar along ``axis``: the palm normal
    (+z) faces the region (against ``n`` made perpendicular to the axis), the knuckle line (+y)
    along the axis (either way, at random), so that the fingers (+x) curl around it; the approach
    and the roll each jittered by up to ``jitter_deg``."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    d = np.asarray(n, float) - float(np.dot(n, a)) * a
    if np.linalg.norm(d) < 1e-6:
        d = _perpendicular(a[None])[0]
    d /= np.linalg.norm(d)
    jit = np.deg2rad(jitter_deg)
    turn = rng.uniform(-jit, jit, count)[:, None]               # the approach turned about the bar
    dirs = np.cos(turn) * d + np.sin(turn) * np.cross(a, d)
    z = -dirs
    y = a[None] * rng.choice([-1.0, 1.0], count)[:, None]
    x = np.cross(y, z)
    roll = rng.uniform(-jit, jit, count)[:, None]               # about the palm normal
    x, y = np.cos(roll) * x + np.sin(roll) * y, -np.sin(roll) * x + np.cos(roll) * y
    return np.stack([x, y, z], axis=2), dirs


def top_seed_count(top_fraction: float, count: int) -> int:
    """How many of ``count`` seeds approach from above (the last ones, ``initial_poses``)."""
    return int(round(float(np.clip(top_fraction, 0.0, 1.0)) * count))


def bar_seed_count(bar_fraction: float, top_fraction: float, count: int) -> int:
    """How many of ``count`` seeds lie across the region's long axis (the first ones, ``initial_poses``)."""
    return min(int(round(float(np.clip(bar_fraction, 0.0, 1.0)) * count)), count - top_seed_count(top_fraction, count))


def initial_poses(model: HandModel, targets: np.ndarray, points: np.ndarray, normals: np.ndarray,
                  com: np.ndarray, count: int, rng: np.random.Generator, init_flex: float = 0.3,
                  distance: tuple[float, float] = (0.01, 0.04), cone_deg: float = 25.0,
                  top_fraction: float = 0.0, bar_fraction: float = 0.0, pinch_roll: bool = False):
    """Positions (B, 3), rotations (B, 3, 3) and joints (B, J) of ``count`` seeds.

    With ``top_fraction`` > 0, that share of the seeds (the last ones) approaches from above
    instead (the cone around +z, palm facing down), whatever the region's normal: the pose that
    hooks over a rim or straddles a part lying flat, which a palm facing the region's side never
    reaches. With ``bar_fraction`` > 0, that share (the first ones) lays the palm across the
    region's long axis instead (``bar_axis``, ``bar_rotations``): the fingers then close around a
    handle, or around an upright body, rather than along it. With ``pinch_roll`` (the pinch family:
    ``targets`` the thumb's face point, then the fingers'), every seed's roll puts the thumb toward
    the first target and the fingers toward the others (``pinch_rotations``), the midpoint of the
    thumb and finger pads over the targets' centroid."""
    centroid, n = contact_frame(targets, points, normals, com)
    flex = flexion_mask(model).astype(float)
    c_local = rest_candidates(model, init_flex * flex).mean(axis=0)          # (3,)
    n_top = top_seed_count(top_fraction, count)
    n_bar = bar_seed_count(bar_fraction, top_fraction, count)
    m = count - n_bar              # the other seeds: drawn first, exactly as a batch of m alone
    joints = init_flex * flex + rng.uniform(-0.15, 0.15, (m, len(model.joints)))
    dirs = _cone_directions(n, m, np.deg2rad(cone_deg), rng)
    if n_top:
        dirs[m - n_top:] = _cone_directions(np.array([0.0, 0.0, 1.0]), n_top, np.deg2rad(cone_deg), rng)
    if pinch_roll and len(targets) >= 2:
        thumb, fingers = pinch_pad_masks(model)
        rest = rest_candidates(model, init_flex * flex)
        t_loc, f_loc = rest[thumb].mean(axis=0), rest[fingers].mean(axis=0)
        rots = pinch_rotations(dirs, targets[1:].mean(axis=0) - targets[0], f_loc - t_loc, rng)
        c_local = 0.5 * (t_loc + f_loc)
    else:
        rots = palm_rotations(dirs, rng)
    gap = rng.uniform(*distance, m)[:, None]
    if n_bar:                      # then the bar seeds, placed first in the batch
        bar_rots, bar_dirs = bar_rotations(n, bar_axis(targets), n_bar, rng)
        joints = np.concatenate([init_flex * flex + rng.uniform(-0.15, 0.15, (n_bar, len(model.joints))), joints])
        gap = np.concatenate([rng.uniform(*distance, n_bar)[:, None], gap])
        rots, dirs = np.concatenate([bar_rots, rots]), np.concatenate([bar_dirs, dirs])
    joints = np.clip(joints, model.lower, model.upper)
    pos = centroid + dirs * gap - rots @ c_local
    return pos, rots, joints
