"""Family: CAD-style mechanical parts — ball valve with lever or handwheel, flanged pipe tee/elbow, L-bracket.

Labels: the main casting or pipe is ``body``; flanges, bracket plates and lever arms are ``flange``,
except a lever that a hand wraps around is ``handle``; handwheels and thumb knobs are ``knob``.
"""
from __future__ import annotations

import numpy as np
import trimesh

from bigrasp.objects.families._assemble import FamilyResult, finish
from bigrasp.objects.families._geometry import Piece, box, cylinder, labelled, sphere, torus, tube

CAD_KINDS = ("valve", "tee", "elbow", "bracket")


def _flange(center, axis, r_pipe: float, r_flange: float, thick: float, bolts: int) -> tuple[Piece, list[Piece]]:
    """A flange disc normal to ``axis`` at ``center`` and its bolt-hole cutters."""
    axis = np.asarray(axis, dtype=np.float64)
    disc = cylinder(r_flange, thick, "flange", center=center, axis=axis, sections=40)
    frame = trimesh.geometry.align_vectors([0, 0, 1], axis)[:3, :3]
    rb = 0.5 * (r_pipe + r_flange)
    holes = []
    for k in range(bolts):
        a = 2 * np.pi * k / bolts
        off = frame @ np.array([rb * np.cos(a), rb * np.sin(a), 0.0])
        holes.append(cylinder(0.22 * (r_flange - r_pipe), 3 * thick, "flange", center=np.add(center, off),
                              axis=axis, sections=12))
    return disc, holes


def _pipe_params(rng: np.random.Generator, p: dict) -> None:
    p.update(pipe_r=rng.uniform(0.015, 0.03), flange_ratio=rng.uniform(1.7, 2.3), flange_t=rng.uniform(0.008, 0.014),
             bolts=float(rng.choice([4, 6, 8])), arm=rng.uniform(0.05, 0.09))


def _flanged_ends(p: dict, ends: list[tuple[np.ndarray, np.ndarray]]) -> tuple[list[Piece], list[Piece]]:
    adds, subs = [], []
    for center, axis in ends:
        disc, holes = _flange(center, axis, p["pipe_r"], p["pipe_r"] * p["flange_ratio"], p["flange_t"], int(p["bolts"]))
        adds.append(disc)
        subs += holes
    return adds, subs


def _valve(rng: np.random.Generator, p: dict) -> tuple[list[Piece], list[Piece]]:
    _pipe_params(rng, p)
    p.update(body_r=p["pipe_r"] * rng.uniform(1.4, 1.9), stem_h=rng.uniform(0.03, 0.06),
             actuator=str(rng.choice(["lever", "wheel"])), lever_len=rng.uniform(0.1, 0.18), wheel_r=rng.uniform(0.03, 0.06))
    a, top = p["arm"], p["body_r"] + p["stem_h"]
    adds = [sphere(p["body_r"], "body", subdivisions=3), cylinder(p["pipe_r"], 2 * a, "body", axis=(1, 0, 0)),
            cylinder(0.3 * p["pipe_r"], top, "body", center=(0, 0, 0.5 * top), sections=20)]
    f_adds, subs = _flanged_ends(p, [(np.array([s * a, 0, 0]), np.array([1.0, 0, 0])) for s in (-1, 1)])
    if p["actuator"] == "lever":
        adds.append(box((p["lever_len"], 0.018, 0.008), "handle", center=(0.5 * p["lever_len"] - 0.01, 0, top)))
    else:
        w = p["wheel_r"]
        adds += [torus(w, 0.006, "knob", transform=trimesh.transformations.translation_matrix((0, 0, top)))]
        adds += [box((2 * w, 0.008, 0.006), "knob", center=(0, 0, top), transform=trimesh.transformations.rotation_matrix(
            k * np.pi / 3, [0, 0, 1], [0, 0, top])) for k in range(3)]
    return adds + f_adds, subs


def _tee_or_elbow(rng: np.random.Generator, p: dict) -> tuple[list[Piece], list[Piece]]:
    _pipe_params(rng, p)
    a, r = p["arm"], p["pipe_r"]
    if p["kind"] == "tee":
        adds = [cylinder(r, 2 * a, "body", axis=(1, 0, 0)), cylinder(r, a, "body", center=(0, 0.5 * a, 0), axis=(0, 1, 0))]
        ends = [(np.array([-a, 0, 0]), np.array([1.0, 0, 0])), (np.array([a, 0, 0]), np.array([1.0, 0, 0])),
                (np.array([0, a, 0]), np.array([0, 1.0, 0]))]
    else:
        p["bend_r"] = rng.uniform(1.5, 3.0) * r
        t = np.linspace(0.0, 0.5 * np.pi, 24)
        path = np.stack([p["bend_r"] * (1 - np.cos(t)), p["bend_r"] * np.sin(t), np.zeros_like(t)], 1)
        path = np.concatenate([[[0.0, -0.3 * a, 0.0]], path, [path[-1] + [0.3 * a, 0.0, 0.0]]])
        adds = [tube(path, r, r, "body", ref=(0.0, 0.0, 1.0), sections=32)]
        ends = [(path[0], np.array([0, 1.0, 0])), (path[-1], np.array([1.0, 0, 0]))]
    f_adds, subs = _flanged_ends(p, ends)
    return adds + f_adds, subs


def _bracket(rng: np.random.Generator, p: dict) -> tuple[list[Piece], list[Piece]]:
    p.update(plate_w=rng.uniform(0.04, 0.08), base_len=rng.uniform(0.05, 0.1), wall_h=rng.uniform(0.05, 0.1),
             plate_t=rng.uniform(0.005, 0.01), knob_r=rng.uniform(0.01, 0.018))
    w, L, H, t = p["plate_w"], p["base_len"], p["wall_h"], p["plate_t"]
    adds = [box((L, w, t), "flange", center=(0.5 * L, 0, 0.5 * t)), box((t, w, H), "body", center=(0.5 * t, 0, 0.5 * H))]
    tri = trimesh.creation.extrude_polygon(
        __import__("shapely.geometry", fromlist=["Polygon"]).Polygon([(t, t), (0.7 * L, t), (t, 0.7 * H)]), 0.006)
    tri.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    tri.apply_translation((0, 0.003, 0))
    adds.append(labelled(tri, "body"))
    kz = 0.6 * H
    adds += [cylinder(0.004, 0.03, "knob", center=(-0.01, 0, kz), axis=(1, 0, 0), sections=16),
             cylinder(p["knob_r"], 0.012, "knob", center=(-0.025, 0, kz), axis=(1, 0, 0), sections=10)]
    subs = [cylinder(0.004, 3 * t, "flange", center=(0.75 * L, s * 0.25 * w, 0.5 * t), sections=16) for s in (-1, 1)]
    return adds, subs


def cad(rng: np.random.Generator) -> FamilyResult:
    """A mechanical part of a random kind; centred in x, y and resting on z=0."""
    p = {"kind": str(rng.choice(CAD_KINDS))}
    if p["kind"] == "valve":
        adds, subs = _valve(rng, p)
    elif p["kind"] in ("tee", "elbow"):
        adds, subs = _tee_or_elbow(rng, p)
    else:
        adds, subs = _bracket(rng, p)
    return finish(adds, p, subs=subs, center_xy=True)
