"""Object masses for the lift test: the real YCB mass where the mesh is a YCB scan, else a
realistic per-category mass.

Why a table and not density x volume: the generated lidded pots, kitchen pots and kettles are
solid inside (their mesh is the closed outer shell), so a uniform density over the enclosed
volume makes them several kilograms heavier than the kitchenware they model. The table gives
typical empty-object masses (kg) of each category; a user's mesh of a listed category gets its
category's mass, and only an unknown category falls back to the simulator's uniform density.
"""
from __future__ import annotations

from pathlib import Path

from bigrasp.paths import checkout_dir, resolve_under_home
from bigrasp.sim.object_body import load_ycb_masses, mass_for_mesh

# kg; typical empty household objects of the paper's 8 categories (interpretation, see module doc)
CATEGORY_MASSES: dict[str, float] = {
    "mug": 0.35, "pot": 1.0, "pan": 0.9, "tool": 0.45,
    "kitchen_pot": 1.6, "vase": 0.6, "kettle": 0.9, "cad": 0.5,
}
DEFAULT_YCB_SOURCES = "../shared/meshes/ycb/SOURCES.md"   # under the project home

_YCB_CACHE: dict[str, dict[str, float]] = {}


def _locate(sources_md: str | Path) -> Path:
    """Under the project home, else beside the checkout that holds this package (the shared/
    folder sits next to the repository even when BIGRASP_HOME points elsewhere)."""
    path = resolve_under_home(sources_md)
    checkout = checkout_dir()
    if path.is_file() or Path(sources_md).is_absolute() or checkout is None:
        return path
    return (checkout / sources_md).resolve()


def ycb_masses(sources_md: str | Path | None = DEFAULT_YCB_SOURCES) -> dict[str, float]:
    """The YCB mass table (keys: relative paths and stems), empty if the file is absent."""
    if sources_md is None:
        return {}
    path = _locate(sources_md)
    key = str(path)
    if key not in _YCB_CACHE:
        _YCB_CACHE[key] = load_ycb_masses(path) if path.is_file() else {}
    return _YCB_CACHE[key]


def object_mass(mesh_path: str | Path, category: str | None, table: dict[str, float] | None = None,
                ycb_sources: str | Path | None = DEFAULT_YCB_SOURCES) -> tuple[float | None, str]:
    """(mass in kg or None, source): the YCB mass by file stem, else ``table[category]``, else None
    (the simulator then uses its uniform density). ``source`` is "ycb", "category" or "density"."""
    real = mass_for_mesh(mesh_path, ycb_masses(ycb_sources))
    if real is not None:
        return float(real), "ycb"
    table = CATEGORY_MASSES if table is None else table
    if category is not None and category in table:
        return float(table[category]), "category"
    return None, "density"
