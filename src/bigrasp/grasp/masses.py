"""Object masses for the lift test: the real YCB mass where the mesh is a YCB scan, else a
realistic per-category mass.

Why a table and not density x volume: the generated lidded pots, kitchen pots and kettles are
solid inside (their mesh is the closed outer shell), so a uniform density over the enclosed
volume makes them several kilograms heavier than the kitchenware they model. The table gives
typical empty-object masses (kg) of each category; a user's mesh of a listed category gets its
category's mass, and only an unknown category falls back to the simulator's uniform density.
"""
from __future__ import annotations

import math
from pathlib import Path

from bigrasp.errors import InputError
from bigrasp.paths import checkout_dir, resolve_under_home
from bigrasp.sim.object_body import load_ycb_masses, mass_for_mesh

# kg; typical empty household objects of the paper's 8 categories (interpretation, see module doc)
CATEGORY_MASSES: dict[str, float] = {
    "mug": 0.35, "pot": 1.0, "pan": 0.9, "tool": 0.45,
    "kitchen_pot": 1.6, "vase": 0.6, "kettle": 0.9, "cad": 0.5,
}
DEFAULT_YCB_SOURCES = str(Path(__file__).with_name("ycb_masses.md"))   # shipped with the package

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
                ycb_sources: str | Path | None = DEFAULT_YCB_SOURCES, given: float | None = None,
                given_source: str = "user") -> tuple[float | None, str]:
    """(mass in kg or None, source): a ``given`` mass (`bigrasp predict --mass`, or a ``.mass.txt``
    sidecar: ``source`` is then ``given_source``, "user" or "sidecar"), else the YCB mass by file
    stem, else ``table[category]``, else None (the simulator then uses its uniform density).
    ``source`` is "user"/"sidecar", "ycb", "category" or "density"."""
    if given is not None:
        return float(given), given_source
    real = mass_for_mesh(mesh_path, ycb_masses(ycb_sources))
    if real is not None:
        return float(real), "ycb"
    table = CATEGORY_MASSES if table is None else table
    if category is not None and category in table:
        return float(table[category]), "category"
    return None, "density"


# --- masses a user gives, and a check on the density estimate ---------------------------------

SIDECAR_SUFFIX = ".mass.txt"   # <mesh stem>.mass.txt beside the mesh, as <mesh stem>.labels.txt


def parse_mass(text: str, source: str | Path) -> float:
    """One positive finite number of kilograms from ``text`` (``#`` starts a comment), else an
    ``InputError`` naming ``source`` (the ``--mass`` flag or the sidecar file)."""
    body = " ".join(line.split("#", 1)[0].strip() for line in str(text).splitlines()).strip()
    try:
        value = float(body) if len(body.split()) == 1 else math.nan
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise InputError(source, f"expected one positive number of kilograms, got {body!r}")
    return value


def sidecar_path(mesh_path: str | Path) -> Path:
    """``pan.obj`` -> ``pan.mass.txt`` beside it (the ``pan.labels.txt`` convention)."""
    return Path(mesh_path).with_suffix(SIDECAR_SUFFIX)


def sidecar_mass(mesh_path: str | Path) -> float | None:
    """The mass in the mesh's ``.mass.txt`` sidecar, None when there is none; a malformed or
    unreadable one is an ``InputError`` naming that file."""
    path = sidecar_path(mesh_path)
    if not path.is_file():
        return None
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(path, f"unreadable: {exc}") from exc
    return parse_mass(text, path)


# kg/m^3 of the bounding box ("effective density" = mass / box volume) that a household object
# plausibly has. The scanned YCB objects (their published masses over their
# meshes' boxes) span 34 (pitcher, an empty thin shell) to 761 (adjustable wrench, flat steel);
# plate 154, bowl 103, mug 133, mustard 487, bleach 651. The bounds leave a factor ~1.7-2 either
# side: a full water bottle or a cast-iron pan stays well under 1500; a scan at the simulator's
# uniform density over its thin walls (YCB plate 0.029 kg, 16 kg/m^3) falls under 20.
PLAUSIBLE_BOX_DENSITY = (20.0, 1500.0)


def mass_plausibility(mass: float, mesh_extents, sidecar: str = "<mesh>.mass.txt",
                      bounds: tuple[float, float] = PLAUSIBLE_BOX_DENSITY) -> str | None:
    """A warning when an estimated ``mass`` (kg) is far from what an object of bounding-box
    ``mesh_extents`` (m) plausibly weighs (``bounds`` times the box volume), else None."""
    ext = [float(e) for e in mesh_extents]
    v_box = math.prod(ext)
    if not (math.isfinite(v_box) and v_box > 0 and math.isfinite(mass)):
        return None
    lo, hi = bounds[0] * v_box, bounds[1] * v_box
    if lo <= mass <= hi:
        return None
    word, limit = ("light", lo) if mass < lo else ("heavy", hi)
    size = " x ".join(f"{e:.2f}" for e in ext)
    return (f"estimated mass {mass:.3g} kg is implausibly {word} for a {size} m object "
            f"({'under' if mass < lo else 'over'} {limit:.3g} kg); pass --mass KG or a {sidecar} sidecar")
