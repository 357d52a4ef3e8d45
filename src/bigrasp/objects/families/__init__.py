"""Parametric, seeded, part-labelled household-object families for the paper's 8 categories.

``generate_object(category, seed)`` draws the family's parameters from
``numpy.random.default_rng(seed)`` and returns a watertight :class:`PartMesh` in metres, z up,
resting on z=0, with one part id per face (see ``_assemble`` for how labels survive the union).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from bigrasp.objects.families._assemble import FamilyResult
from bigrasp.objects.families.cad import cad
from bigrasp.objects.families.cookware import kitchen_pot, mug, pan, pot
from bigrasp.objects.families.tools import tool
from bigrasp.objects.families.vessels import kettle, vase
from bigrasp.objects.parts import CATEGORIES, PartMesh

FAMILIES: dict[str, Callable[[np.random.Generator], FamilyResult]] = {
    "mug": mug, "pot": pot, "pan": pan, "tool": tool,
    "kitchen_pot": kitchen_pot, "vase": vase, "kettle": kettle, "cad": cad,
}
assert tuple(FAMILIES) == CATEGORIES

# The parameter that names each family's discrete style (handle shape, tool or part kind, profile):
# the variation a network trained on a few objects must have seen (``datasets.plan`` stratifies the
# training split over it).
STYLE_PARAMS: dict[str, str] = {
    "mug": "handle_style", "pot": "handle_style", "pan": "helper", "tool": "kind",
    "kitchen_pot": "handle_style", "vase": "shape", "kettle": "handle_style", "cad": "kind",
}


def generate_object(category: str, seed: int) -> PartMesh:
    """The object of ``category`` drawn with ``seed``; raises ValueError for an unknown category."""
    if category not in FAMILIES:
        raise ValueError(f"unknown object category {category!r}; expected one of {', '.join(FAMILIES)}")
    result = FAMILIES[category](np.random.default_rng(seed))
    return PartMesh(mesh=result.mesh, face_parts=result.face_parts, category=category, seed=int(seed),
                    name=f"{category}_{int(seed):04d}", params=dict(result.params))


def family_style(category: str, seed: int) -> str:
    """The discrete style (``STYLE_PARAMS``) of the object ``generate_object(category, seed)`` gives."""
    if category not in FAMILIES:
        raise ValueError(f"unknown object category {category!r}; expected one of {', '.join(FAMILIES)}")
    params = FAMILIES[category](np.random.default_rng(seed)).params
    return str(params[STYLE_PARAMS[category]])


__all__ = ["FAMILIES", "STYLE_PARAMS", "FamilyResult", "family_style", "generate_object"]
