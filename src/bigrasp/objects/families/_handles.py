"""Handle paths attached to a revolved wall: loop/D, ring, straight bar, top arch, side ears.

Paths live in the vertical plane through the body axis at azimuth ``az`` (local coordinate
``s`` = distance from the axis) unless noted; each starts and ends ``depth`` inside the wall.
"""
from __future__ import annotations

import numpy as np

from bigrasp.objects.families._geometry import Piece, tube
from bigrasp.objects.families._vessel import RadiusFn


def _to_world(s: np.ndarray, z: np.ndarray, az: float) -> np.ndarray:
    return np.stack([s * np.cos(az), s * np.sin(az), z], axis=1)  # (n, 3)


def _tangent(az: float) -> np.ndarray:
    return np.array([-np.sin(az), np.cos(az), 0.0])


def loop_handle(r_fn: RadiusFn, z_top: float, z_bot: float, reach: float, squareness: float,
                az: float, depth: float, half_w: float, half_t: float, n: int = 40) -> Piece:
    """C- (squareness 2) to D-shaped (squareness ~6) loop: a superellipse arc out of the wall."""
    t = np.linspace(0.0, np.pi, n)
    e = 2.0 / squareness
    zc, hz = 0.5 * (z_top + z_bot), 0.5 * (z_top - z_bot)
    z = zc + hz * np.sign(np.cos(t)) * np.abs(np.cos(t)) ** e
    s = r_fn(z) + reach * np.abs(np.sin(t)) ** e
    s[0], s[-1] = r_fn(np.array([z_top]))[0], r_fn(np.array([z_bot]))[0]
    s = np.concatenate([[s[0] - depth], s, [s[-1] - depth]])
    z = np.concatenate([[z[0]], z, [z[-1]]])
    return tube(_to_world(s, z, az), half_w, half_t, "handle", ref=_tangent(az))


def ring_handle(r_fn: RadiusFn, z_c: float, ring_r: float, az: float, half: float) -> Piece:
    """A small closed ring (teacup style) whose inner side sinks into the wall at height ``z_c``."""
    t = np.linspace(0.0, 2 * np.pi, 36, endpoint=False)
    s = r_fn(np.array([z_c]))[0] + 0.75 * ring_r + ring_r * np.cos(t)
    z = z_c + ring_r * np.sin(t)
    return tube(_to_world(s, z, az), half, half, "handle", ref=_tangent(az), closed=True)


def straight_handle(r_fn: RadiusFn, z0: float, length: float, rise_deg: float, az: float, depth: float,
                    half_w, half_t, taper: float = 1.0, n: int = 14) -> Piece:
    """A long bar leaving the wall radially at ``z0`` and rising at ``rise_deg``; ``taper`` scales its end."""
    r0 = r_fn(np.array([z0]))[0]
    u = np.linspace(0.0, 1.0, n)
    rise = np.radians(rise_deg)
    s = np.concatenate([[r0 - depth, r0 + 0.012], r0 + 0.012 + length * u[1:] * np.cos(rise)])
    z = np.concatenate([[z0, z0], z0 + length * u[1:] * np.sin(rise)])
    scale = np.concatenate([[1.0, 1.0], 1.0 + (taper - 1.0) * u[1:]])
    return tube(_to_world(s, z, az), np.asarray(half_w) * scale, np.asarray(half_t) * scale,
                "handle", ref=_tangent(az))


def ear_handle(r_fn: RadiusFn, z0: float, reach: float, span: float, az: float, depth: float,
               half: float, n: int = 24) -> Piece:
    """A horizontal U-shaped ear (stock-pot style) in the plane z = z0, centred on azimuth ``az``."""
    r0 = r_fn(np.array([z0]))[0]
    t = np.linspace(-np.pi / 2, np.pi / 2, n)
    radial = r0 + reach * np.cos(t)
    side = 0.5 * span * np.sin(t)
    radial = np.concatenate([[r0 - depth], radial, [r0 - depth]])
    side = np.concatenate([[side[0]], side, [side[-1]]])
    d, tg = np.array([np.cos(az), np.sin(az), 0.0]), _tangent(az)
    path = radial[:, None] * d + side[:, None] * tg + np.array([0.0, 0.0, z0])
    return tube(path, half, half, "handle", ref=np.array([0.0, 0.0, 1.0]))


def arch_handle(x_half: float, z_foot: float, height: float, az: float, half_w: float, half_t: float,
                n: int = 36) -> Piece:
    """A top arch (kettle style) from -x_half to +x_half over the body, feet sunk below ``z_foot``."""
    t = np.linspace(0.0, np.pi, n)
    s = x_half * np.cos(t)
    z = z_foot + height * np.sin(t)
    s = np.concatenate([[s[0]], s, [s[-1]]])
    z = np.concatenate([[z_foot - 0.015], z, [z_foot - 0.015]])
    return tube(_to_world(s, z, az), half_w, half_t, "handle", ref=_tangent(az))
