"""Families: mug, pot (saucepan), pan (frying pan), kitchen_pot (stock pot with two side handles).

Each family draws its parameters from a ``numpy.random.Generator`` at realistic sizes (metres)
and builds ``outer solid + handles (+ lid) - cavity`` (open) or ``solid + lid + knob`` (lidded).
"""
from __future__ import annotations

import numpy as np

from bigrasp.objects.families import _handles as hd
from bigrasp.objects.families._assemble import FamilyResult, finish
from bigrasp.objects.families._vessel import cavity, lid_with_knob, outer_solid, wall_radius


def _vessel(p: dict, handles: list, lidded: bool) -> FamilyResult:
    """Shared assembly: body (+ lid) with handles, hollowed unless lidded."""
    r_fn = wall_radius(p["r_bottom"], p["r_top"], p["height"], p["bulge"])
    body = outer_solid(r_fn, p["height"], p["rim_band"])
    adds = [body] + [h(r_fn) for h in handles]
    if lidded:
        r_lid = float(r_fn(np.array([p["height"]]))[0]) - p["wall"]
        adds += lid_with_knob(r_lid, p["height"], p["lid_dome"], p["knob_r"], p["knob_h"], p["knob_style"])
        return finish(adds, p)
    hollow = cavity(r_fn, p["height"], p["wall"], p["floor"], p["rim_band"])
    return finish(adds, p, subs=[hollow])


def _lid_params(rng: np.random.Generator, p: dict, prob: float) -> bool:
    lidded = bool(rng.random() < prob)
    p.update(lidded=float(lidded), lid_dome=rng.uniform(0.008, 0.025), knob_r=rng.uniform(0.008, 0.015),
             knob_h=rng.uniform(0.010, 0.022), knob_style=str(rng.choice(["ball", "disc"])))
    return lidded


def mug(rng: np.random.Generator) -> FamilyResult:
    """A mug: open hollow cup (body), top band (rim), one side handle (loop, D or ring)."""
    r = rng.uniform(0.033, 0.048)
    h = rng.uniform(0.075, 0.12)
    p = dict(r_bottom=r * rng.uniform(0.8, 1.05), r_top=r * rng.uniform(0.95, 1.2), height=h,
             bulge=rng.uniform(-0.003, 0.006), wall=rng.uniform(0.0035, 0.006), floor=rng.uniform(0.006, 0.012),
             rim_band=rng.uniform(0.007, 0.012), handle_style=str(rng.choice(["loop", "D", "ring"])),
             handle_span=rng.uniform(0.45, 0.8), handle_center=rng.uniform(0.45, 0.6),
             handle_reach=rng.uniform(0.02, 0.038), handle_square=rng.uniform(2.0, 6.0),
             handle_w=rng.uniform(0.004, 0.009), handle_t=rng.uniform(0.0035, 0.006),
             handle_az=rng.uniform(-np.pi, np.pi))
    zc = p["handle_center"] * h
    if p["handle_style"] == "ring":
        ring_r = rng.uniform(0.012, 0.02)
        p["ring_r"] = ring_r
        zc = min(zc + 0.1 * h, h - ring_r - p["handle_t"] - p["rim_band"])
        handle = lambda f: hd.ring_handle(f, zc, ring_r, p["handle_az"], p["handle_t"])  # noqa: E731
    else:
        sq = 2.0 if p["handle_style"] == "loop" else max(p["handle_square"], 4.0)
        half = 0.5 * min(p["handle_span"] * h, 2 * min(zc, h - zc) - 2 * p["handle_t"] - 0.01)
        handle = lambda f: hd.loop_handle(f, zc + half, zc - half, p["handle_reach"], sq, p["handle_az"],  # noqa: E731
                                          0.5 * p["wall"], p["handle_w"], p["handle_t"])
    return _vessel(p, [handle], lidded=False)


def pot(rng: np.random.Generator) -> FamilyResult:
    """A saucepan: body, rim, one long side handle (straight, tapered or loop), optional lid + knob."""
    r = rng.uniform(0.07, 0.11)
    p = dict(r_bottom=r, r_top=r * rng.uniform(1.0, 1.1), height=rng.uniform(0.065, 0.13), bulge=0.0,
             wall=rng.uniform(0.003, 0.005), floor=rng.uniform(0.004, 0.008), rim_band=rng.uniform(0.008, 0.014),
             handle_style=str(rng.choice(["straight", "tapered", "loop"])), handle_len=rng.uniform(0.13, 0.21),
             handle_rise=rng.uniform(5.0, 25.0), handle_w=rng.uniform(0.008, 0.013),
             handle_t=rng.uniform(0.005, 0.008), handle_drop=rng.uniform(0.012, 0.03))
    lidded = _lid_params(rng, p, 0.5)
    z0 = p["height"] - p["handle_drop"]
    if p["handle_style"] == "loop":
        handle = lambda f: hd.ear_handle(f, z0, p["handle_len"], 2.2 * p["handle_w"] + 0.02, 0.0,  # noqa: E731
                                         0.5 * p["wall"], 0.6 * p["handle_t"])
    else:
        taper = 1.0 if p["handle_style"] == "straight" else 1.35
        handle = lambda f: hd.straight_handle(f, z0, p["handle_len"], p["handle_rise"], 0.0,  # noqa: E731
                                              0.5 * p["wall"], p["handle_w"], p["handle_t"], taper)
    return _vessel(p, [handle], lidded)


def pan(rng: np.random.Generator) -> FamilyResult:
    """A frying pan: shallow wide flared body, rim, long straight handle (optional helper handle)."""
    r = rng.uniform(0.08, 0.13)
    h = rng.uniform(0.03, 0.06)
    p = dict(r_bottom=r, r_top=r + h * rng.uniform(0.3, 0.9), height=h, bulge=rng.uniform(0.0, 0.004),
             wall=rng.uniform(0.003, 0.005), floor=rng.uniform(0.003, 0.006), rim_band=rng.uniform(0.005, 0.009),
             handle_len=rng.uniform(0.16, 0.25), handle_rise=rng.uniform(4.0, 18.0),
             handle_w=rng.uniform(0.009, 0.014), handle_t=rng.uniform(0.005, 0.008),
             handle_taper=rng.uniform(0.9, 1.4), helper=float(rng.random() < 0.3))
    z0 = 0.6 * h
    handles = [lambda f: hd.straight_handle(f, z0, p["handle_len"], p["handle_rise"], 0.0, 0.5 * p["wall"],
                                            p["handle_w"], p["handle_t"], p["handle_taper"])]
    if p["helper"]:
        handles.append(lambda f: hd.ear_handle(f, z0, 0.03, 0.05, np.pi, 0.5 * p["wall"], 0.005))
    return _vessel(p, handles, lidded=False)


def kitchen_pot(rng: np.random.Generator) -> FamilyResult:
    """A stock pot: tall body, rim, TWO opposite side handles (loop, ear or bar), optional lid + knob."""
    r = rng.uniform(0.09, 0.15)
    p = dict(r_bottom=r, r_top=r * rng.uniform(0.98, 1.06), height=r * rng.uniform(0.8, 1.5),
             bulge=rng.uniform(0.0, 0.006), wall=rng.uniform(0.003, 0.005), floor=rng.uniform(0.005, 0.01),
             rim_band=rng.uniform(0.01, 0.016), handle_style=str(rng.choice(["loop", "ear", "bar"])),
             handle_drop=rng.uniform(0.02, 0.04), handle_reach=rng.uniform(0.025, 0.045),
             handle_span=rng.uniform(0.05, 0.09), handle_t=rng.uniform(0.005, 0.008))
    lidded = _lid_params(rng, p, 0.6)
    z0 = p["height"] - p["handle_drop"]
    handles = [_pot_ear(p, z0, az) for az in (0.0, np.pi)]
    return _vessel(p, handles, lidded)


def _pot_ear(p: dict, z0: float, az: float):
    """One side handle of a stock pot, by style."""
    style, d = p["handle_style"], 0.5 * p["wall"]
    if style == "loop":
        return lambda f: hd.loop_handle(f, z0 + 0.012, z0 - 0.03, p["handle_reach"], 4.0, az, d,
                                        0.5 * p["handle_span"], p["handle_t"])
    if style == "ear":
        return lambda f: hd.ear_handle(f, z0, p["handle_reach"], p["handle_span"], az, d, p["handle_t"])
    return lambda f: hd.straight_handle(f, z0, p["handle_reach"], 0.0, az, d, 0.5 * p["handle_span"],
                                        p["handle_t"])
