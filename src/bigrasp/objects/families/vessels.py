"""Families: vase (base, belly, neck, rim; hollow, no handle) and kettle (body, handle, spout, lid, knob)."""
from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from bigrasp.objects.families import _handles as hd
from bigrasp.objects.families._assemble import FamilyResult, finish
from bigrasp.objects.families._geometry import Piece, revolve_profile, tube
from bigrasp.objects.families._vessel import lid_with_knob, outer_solid, wall_radius

VASE_SHAPES = ("amphora", "bottle", "bulb", "cylinder")


def _vase_radius(p: dict) -> PchipInterpolator:
    """Smooth monotone-piecewise r(z) through base, belly, shoulder, neck and lip control points."""
    h = p["height"]
    z = np.array([0.0, p["base_h"], p["belly_z"] * h, p["neck_z"] * h, 0.5 * (p["neck_z"] + 1.0) * h, h])
    r = np.array([p["base_r"], p["base_r"] * 0.96, p["belly_r"], p["neck_r"], p["neck_r"] * 0.97, p["lip_r"]])
    return PchipInterpolator(z, r)


def _vase_profile(p: dict, r_fn: PchipInterpolator, n: int = 28) -> tuple[np.ndarray, list[str]]:
    """Outer wall up, across the lip, inner wall (offset by ``wall``) down to the floor; parts by height."""
    h, t, fl = p["height"], p["wall"], p["floor"]
    z_out = np.unique(np.concatenate([np.linspace(0.0, h, n), [p["base_h"], p["neck_z"] * h, h - p["rim_band"]]]))
    z_in = np.unique(np.concatenate([z_out[(z_out > fl) & (z_out < h)], [fl]]))[::-1]
    inner = np.stack([np.maximum(r_fn(z_in) - t, 0.004), z_in], 1)
    pts = np.concatenate([[[0.0, 0.0]], np.stack([r_fn(z_out), z_out], 1),
                          [[max(float(r_fn(h)) - t, 0.004), h]], inner, [[0.0, fl]]])

    def part(zm: float) -> str:
        if zm >= h - p["rim_band"]:
            return "rim"
        if zm >= p["neck_z"] * h:
            return "neck"
        return "base" if zm <= p["base_h"] else "body"
    mids = 0.5 * (pts[1:-2, 1] + pts[2:-1, 1])
    return pts, ["base"] + [part(z) for z in mids] + ["body"]


def vase(rng: np.random.Generator) -> FamilyResult:
    """A hollow open vase whose outline is one of four shapes with random proportions."""
    shape = str(rng.choice(VASE_SHAPES))
    h = rng.uniform(0.18, 0.38)
    belly = rng.uniform(0.055, 0.1)
    neck = {"amphora": 0.45, "bottle": 0.3, "bulb": 0.35, "cylinder": 0.8}[shape] * belly * rng.uniform(0.85, 1.15)
    p = dict(shape=shape, height=h, belly_r=belly, neck_r=max(neck, 0.02),
             base_r=belly * rng.uniform(0.45, 0.8), base_h=rng.uniform(0.01, 0.02),
             belly_z={"amphora": 0.45, "bottle": 0.3, "bulb": 0.3, "cylinder": 0.5}[shape] * rng.uniform(0.85, 1.15),
             neck_z={"amphora": 0.72, "bottle": 0.6, "bulb": 0.62, "cylinder": 0.85}[shape] * rng.uniform(0.92, 1.06),
             wall=rng.uniform(0.004, 0.006), floor=rng.uniform(0.012, 0.02), rim_band=rng.uniform(0.008, 0.014))
    p["lip_r"] = p["neck_r"] * rng.uniform(1.05, 1.45)
    pts, parts = _vase_profile(p, _vase_radius(p))
    return finish([revolve_profile(pts, parts, 56)], p)


def kettle(rng: np.random.Generator) -> FamilyResult:
    """A kettle: closed body with lid + knob, a tapered spout, and a top-arch or side handle opposite it."""
    r = rng.uniform(0.07, 0.1)
    h = r * rng.uniform(1.0, 1.8)
    p = dict(r_bottom=r, r_top=r * rng.uniform(0.55, 0.9), height=h, bulge=r * rng.uniform(0.0, 0.2),
             wall=rng.uniform(0.01, 0.02), rim_band=rng.uniform(0.006, 0.01), lid_dome=rng.uniform(0.008, 0.02),
             knob_r=rng.uniform(0.009, 0.014), knob_h=rng.uniform(0.008, 0.016), knob_style=str(rng.choice(["ball", "disc"])),
             handle_style=str(rng.choice(["top", "side"])), handle_w=rng.uniform(0.008, 0.013),
             handle_t=rng.uniform(0.006, 0.009), handle_reach=rng.uniform(0.035, 0.06),
             spout_z=rng.uniform(0.15, 0.35), spout_len=rng.uniform(0.07, 0.13), spout_rise=rng.uniform(30.0, 55.0),
             spout_r0=rng.uniform(0.012, 0.02), spout_r1=rng.uniform(0.005, 0.009))
    r_fn = wall_radius(p["r_bottom"], p["r_top"], h, p["bulge"])
    adds = [outer_solid(r_fn, h, p["rim_band"])]
    r_lid = float(r_fn(np.array([h]))[0]) - p["wall"]
    adds += lid_with_knob(r_lid, h, p["lid_dome"], p["knob_r"], p["knob_h"], p["knob_style"])
    adds += [_spout(p, r_fn), _kettle_handle(p, r_fn, r_lid)]
    return finish(adds, p)


def _spout(p: dict, r_fn) -> Piece:
    """A tapered, slightly curved spout leaving the body at azimuth 0 and rising outwards."""
    z0 = p["spout_z"] * p["height"]
    r0 = float(r_fn(np.array([z0]))[0])
    u = np.linspace(0.0, 1.0, 16)
    ang = np.radians(p["spout_rise"]) + 0.35 * u  # curls upward towards the tip
    steps = p["spout_len"] / 15 * np.stack([np.cos(ang), np.sin(ang)], 1)
    sz = np.concatenate([[[r0 - 0.025, z0 - 0.01]], [r0 - 0.005, z0] + np.cumsum(steps, 0)])
    path = np.stack([sz[:, 0], np.zeros(len(sz)), sz[:, 1]], 1)
    radii = np.concatenate([[p["spout_r0"]], p["spout_r0"] + (p["spout_r1"] - p["spout_r0"]) * u])
    return tube(path, radii, radii, "spout", ref=np.array([0.0, 1.0, 0.0]))


def _kettle_handle(p: dict, r_fn, r_lid: float) -> Piece:
    """Top arch spanning the lid, or a side loop opposite the spout (azimuth pi)."""
    h = p["height"]
    if p["handle_style"] == "top":
        x_half = 0.5 * (r_lid + float(r_fn(np.array([h]))[0]))
        return hd.arch_handle(x_half, h, p["lid_dome"] + p["knob_h"] + p["handle_reach"] + 0.02, np.pi / 2,
                              p["handle_w"], p["handle_t"])
    return hd.loop_handle(r_fn, 0.85 * h, 0.35 * h, p["handle_reach"], 3.5, np.pi, 0.01, p["handle_w"], p["handle_t"])
