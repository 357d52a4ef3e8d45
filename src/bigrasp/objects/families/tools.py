"""Family: hand tools lying along x on z=0 — hammer/mallet, screwdriver, wrench.

Labels: the grip is ``handle``, the working end is ``head``, a screwdriver shaft is ``body``.
"""
from __future__ import annotations

import numpy as np
import trimesh

from bigrasp.objects.families._assemble import FamilyResult, finish
from bigrasp.objects.families._geometry import Piece, box, cylinder, revolve_profile, transformed, tube

TOOL_KINDS = ("hammer", "mallet", "screwdriver", "wrench")
Z_TO_X = trimesh.geometry.align_vectors([0, 0, 1], [1, 0, 0])


def _grip(length: float, half_h: float, half_w: float, flare: float) -> Piece:
    """A slightly flared elliptic grip from x=0 to x=length (thicker at the butt)."""
    x = np.linspace(0.0, length, 12)
    scale = 1.0 + flare * (1.0 - x / length) ** 2
    path = np.stack([x, np.zeros_like(x), np.zeros_like(x)], 1)
    return tube(path, half_h * scale, half_w * scale, "handle", ref=(0.0, 0.0, 1.0))


def _hammer(rng: np.random.Generator, p: dict) -> list[Piece]:
    p.update(handle_len=rng.uniform(0.24, 0.36), grip_h=rng.uniform(0.011, 0.016), grip_w=rng.uniform(0.008, 0.012),
             flare=rng.uniform(0.0, 0.35), head_len=rng.uniform(0.08, 0.13), head_t=rng.uniform(0.02, 0.03))
    grip = _grip(p["handle_len"], p["grip_h"], p["grip_w"], p["flare"])
    x_head = p["handle_len"] - 0.4 * p["head_t"]
    if p["kind"] == "mallet":
        p["head_r"] = rng.uniform(0.025, 0.04)
        head = [cylinder(p["head_r"], p["head_len"], "head", center=(x_head, 0, 0), axis=(0, 1, 0))]
    else:
        head = [box((p["head_t"], p["head_len"], p["head_t"]), "head", center=(x_head, 0, 0)),
                cylinder(0.6 * p["head_t"], 0.03, "head", center=(x_head, 0.5 * p["head_len"], 0), axis=(0, 1, 0))]
    return [grip] + head


def _screwdriver(rng: np.random.Generator, p: dict) -> list[Piece]:
    p.update(handle_len=rng.uniform(0.08, 0.13), handle_r=rng.uniform(0.011, 0.018), shaft_len=rng.uniform(0.07, 0.18),
             shaft_r=rng.uniform(0.0025, 0.004), tip=str(rng.choice(["flat", "cross"])))
    L, r = p["handle_len"], p["handle_r"]
    prof = np.array([(0.0, 0.0), (0.8 * r, 0.0), (r, 0.012), (0.92 * r, 0.6 * L), (r, 0.85 * L),
                     (0.55 * r, L), (0.0, L)])
    handle = transformed(revolve_profile(prof, ["handle"] * 6, 40), Z_TO_X)
    x_end = L + p["shaft_len"]
    shaft = cylinder(p["shaft_r"], p["shaft_len"] + 0.01, "body", center=(L + 0.5 * p["shaft_len"] - 0.005, 0, 0),
                     axis=(1, 0, 0), sections=20)
    if p["tip"] == "flat":
        tip = box((0.012, 3.0 * p["shaft_r"], 0.8 * p["shaft_r"]), "head", center=(x_end + 0.004, 0, 0))
    else:
        cone = trimesh.creation.cone(radius=p["shaft_r"], height=0.012, sections=20)
        cone.apply_transform(Z_TO_X)
        cone.apply_translation((x_end - 0.001, 0, 0))
        tip = Piece(cone, np.full(len(cone.faces), 6, dtype=np.int64))
    return [handle, shaft, tip]


def _wrench(rng: np.random.Generator, p: dict) -> tuple[list[Piece], list[Piece]]:
    p.update(handle_len=rng.uniform(0.12, 0.24), bar_w=rng.uniform(0.012, 0.02), bar_t=rng.uniform(0.005, 0.008),
             jaw_r=rng.uniform(0.014, 0.022), ring_end=float(rng.random() < 0.6))
    half, t, rj = 0.5 * p["handle_len"], p["bar_t"], p["jaw_r"]
    adds = [box((p["handle_len"], p["bar_w"], t), "handle")]
    subs = []
    for sign, ring in ((1.0, False), (-1.0, bool(p["ring_end"]))):
        cx = sign * (half + 0.6 * rj)
        adds.append(cylinder(rj, 1.3 * t, "head", center=(cx, 0, 0), sections=32))
        if ring:
            subs.append(cylinder(0.55 * rj, 3 * t, "head", center=(cx, 0, 0), sections=6))
        else:
            turn = trimesh.transformations.rotation_matrix(np.radians(15.0) * sign, [0, 0, 1], [cx, 0, 0])
            subs.append(box((2 * rj, 1.1 * rj, 3 * t), "head", center=(cx + sign * rj * 0.7, 0, 0), transform=turn))
    return adds, subs


def tool(rng: np.random.Generator) -> FamilyResult:
    """A hand tool of a random kind with random proportions, lying along x, centred, resting on z=0."""
    p = {"kind": str(rng.choice(TOOL_KINDS))}
    subs: list[Piece] = []
    if p["kind"] in ("hammer", "mallet"):
        adds = _hammer(rng, p)
    elif p["kind"] == "screwdriver":
        adds = _screwdriver(rng, p)
    else:
        adds, subs = _wrench(rng, p)
    return finish(adds, p, subs=subs, center_xy=True)
