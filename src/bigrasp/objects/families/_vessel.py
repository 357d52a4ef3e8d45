"""Shared pieces of revolved vessels: wall radius laws, outer solids, cavities, lids and knobs.

An open vessel is ``outer solid + handles - cavity``: subtracting the cavity last guarantees that
handle roots never poke into the inside of a cup or pot, whatever the wall slope.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from bigrasp.objects.families._geometry import Piece, cylinder, revolve_profile, sphere

RadiusFn = Callable[[np.ndarray], np.ndarray]


def wall_radius(r_bottom: float, r_top: float, height: float, bulge: float = 0.0) -> RadiusFn:
    """Outer wall radius r(z): a linear taper plus a ``bulge * sin(pi z / H)`` belly."""
    def radius(z: np.ndarray) -> np.ndarray:
        s = np.clip(np.asarray(z, dtype=np.float64) / height, 0.0, 1.0)
        return r_bottom + (r_top - r_bottom) * s + bulge * np.sin(np.pi * s)
    return radius


def _wall_levels(height: float, band: float, n: int) -> np.ndarray:
    """z samples up a wall, with an exact level at ``height - band`` so the rim band is a clean ring."""
    low = np.linspace(0.0, height - band, n)
    return np.concatenate([low, np.linspace(height - band, height, 3)[1:]])


def outer_solid(r_fn: RadiusFn, height: float, rim_band: float, n_z: int = 14,
                bottom_part: str = "body", wall_part: str = "body", sections: int = 48) -> Piece:
    """Closed revolved solid bounded by r_fn, with the top ``rim_band`` of the wall labelled rim."""
    z = _wall_levels(height, rim_band, n_z)
    r = r_fn(z)
    bevel = min(0.003, 0.2 * r[0])
    pts = [(0.0, 0.0), (r[0] - bevel, 0.0)] + [(ri, zi) for ri, zi in zip(r[1:], z[1:])]
    pts[2] = (r[1], max(z[1], bevel))
    parts = [bottom_part, bottom_part] + [wall_part if zi <= height - rim_band + 1e-9 else "rim"
                                          for zi in z[2:]]
    pts.append((0.0, height))
    parts.append("rim")
    return revolve_profile(np.array(pts), parts, sections)


def cavity(r_fn: RadiusFn, height: float, wall: float, floor: float, rim_band: float,
           n_z: int = 14, sections: int = 48) -> Piece:
    """The hollow of an open vessel: radius r_fn(z) - wall from z=floor up through the open top."""
    z = np.concatenate([np.linspace(floor, height - rim_band, n_z), [height, height + 0.02]])
    r = np.maximum(r_fn(np.minimum(z, height)) - wall, 0.003)
    pts = [(0.0, floor)] + list(zip(r, z)) + [(0.0, height + 0.02)]
    parts = ["body"] + ["body"] * (n_z - 1) + ["rim", "rim", "rim"]
    return revolve_profile(np.array(pts), parts, sections)


def lid_with_knob(r_lid: float, z_seat: float, dome: float, knob_r: float, knob_h: float,
                  knob_style: str, sections: int = 48) -> list[Piece]:
    """A domed lid seated slightly into the body top at ``z_seat`` plus a knob on its crown."""
    s = np.linspace(0.0, 1.0, 8)[1:]
    crown = z_seat + 0.006 + dome
    pts = [(0.0, z_seat - 0.002), (r_lid, z_seat - 0.002), (r_lid, z_seat + 0.006)]
    pts += [(r_lid * np.cos(0.5 * np.pi * si), z_seat + 0.006 + dome * np.sin(0.5 * np.pi * si)) for si in s[:-1]]
    pts += [(0.0, crown)]
    lid = revolve_profile(np.array(pts), ["lid"] * (len(pts) - 1), sections)
    base = crown - 0.002
    if knob_style == "ball":
        knob = [cylinder(knob_r * 0.45, knob_h, "knob", center=(0, 0, base + knob_h / 2), sections=20),
                sphere(knob_r, "knob", center=(0, 0, base + knob_h + 0.5 * knob_r))]
    else:  # "disc": a short post with a wide cap
        knob = [cylinder(knob_r * 0.45, knob_h, "knob", center=(0, 0, base + knob_h / 2), sections=20),
                cylinder(knob_r, 0.3 * knob_h + 0.004, "knob", center=(0, 0, base + knob_h), sections=28)]
    return [lid] + knob
