"""Which objects a dataset holds: the plan the stages work through."""
from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from pathlib import Path

from .config import MESH_SUFFIXES, DataConfig


@dataclass(frozen=True)
class ObjectSpec:
    id: str
    category: str
    split: str           # "train" | "test" | "val"
    seed: int
    source: str          # "generated:<category>" or the user's mesh path
    label_hash: str = "" # content hash of a user's label file, so a corrected file re-runs the stages
    mesh_hash: str = ""  # content hash of a user's mesh file, so a mesh edited in place re-runs them too

    def as_dict(self) -> dict:
        return asdict(self)


def object_seed(base_seed: int, category: str, index: int) -> int:
    """A stable per-object seed: the same (seed, category, index) always gives the same object."""
    digest = hashlib.sha256(f"{base_seed}:{category}:{index}".encode()).digest()
    return int.from_bytes(digest[:4], "little") % 100_000


def stratified_train(styles: list[str], n_train: int) -> set[int]:
    """Indices of ``n_train`` training objects covering as many distinct ``styles`` as possible:
    round-robin over the styles in order of first appearance, taking each style's lowest unused
    index. ``stratified_train(["top", "top", "side"], 2) == {0, 2}``."""
    by_style: dict[str, list[int]] = {}
    for i, s in enumerate(styles):
        by_style.setdefault(s, []).append(i)
    queues, picked = list(by_style.values()), []
    while len(picked) < min(n_train, len(styles)):
        for q in queues:
            if q and len(picked) < n_train:
                picked.append(q.pop(0))
    return set(picked)


def plan_generated(cfg: DataConfig, seed: int) -> list[ObjectSpec]:
    """``objects_per_category`` seeded objects per category. The training split is the first
    ``n_train`` objects, or with ``cfg.stratify_styles`` ``n_train`` objects chosen to cover the
    family's styles (``objects.families.STYLE_PARAMS``): the first three seeded kettles all have a
    top handle. Off by default: measured on the 72 test objects both splits share (quick profile,
    one training run each), BCACR 0.646 plain vs 0.615 stratified: kettle, mug, tool and
    kitchen_pot gained (tool .44 -> .66), pan, pot, vase and cad lost, within the spread of one
    training run to the next."""
    from ..objects.families import family_style

    specs = []
    for cat in cfg.categories:
        n_train = cfg.n_train(cat)
        seeds = [object_seed(seed, cat, i) for i in range(cfg.objects_per_category)]
        train = (stratified_train([family_style(cat, s) for s in seeds], n_train) if cfg.stratify_styles
                 else set(range(n_train)))
        for i, s in enumerate(seeds):
            specs.append(ObjectSpec(id=f"{cat}_{i:03d}", category=cat,
                                    split="train" if i in train else "test",
                                    seed=s, source=f"generated:{cat}"))
        for i in range(cfg.objects_per_category, cfg.objects_per_category + cfg.val_per_category):
            specs.append(ObjectSpec(id=f"{cat}_{i:03d}", category=cat, split="val",
                                    seed=object_seed(seed, cat, i), source=f"generated:{cat}"))
    return specs


def guess_category(path: Path) -> str:
    """A user mesh's category from its folder or file name (``mug/…``, ``…_kettle.obj``), else 'unknown'."""
    from ..objects.parts import CATEGORIES

    words = [path.parent.name.lower(), path.stem.lower()]
    aliases = {"pitcher": "kettle", "teapot": "kettle", "bottle": "vase", "hammer": "tool",
               "drill": "tool", "wrench": "tool", "screwdriver": "tool", "pan": "pan", "bowl": "pot"}
    for w in words:
        for c in sorted(CATEGORIES, key=len, reverse=True):
            if c in w.split("_") or w.startswith(c) or c in w:
                return c
    for w in words:
        for alias, c in aliases.items():
            if alias in w:
                return c
    return "unknown"


def plan_meshes(folder: Path, seed: int) -> list[ObjectSpec]:
    """Every file in ``folder`` (recursively) that looks like a mesh, plus anything else that is
    neither a label file nor documentation, so that bad files are reported rather than skipped."""
    specs, seen = [], set()
    for p in sorted(folder.rglob("*")):
        if p.is_dir() or _is_companion(p) or any(part.startswith(".") for part in p.relative_to(folder).parts):
            continue                 # hidden files and folders (.git/, .DS_Store) are never inputs
        stem = p.stem if p.suffix.lower() in MESH_SUFFIXES else p.name
        oid = _unique(_slug(stem), seen)
        specs.append(ObjectSpec(id=oid, category=guess_category(p), split="test",
                                seed=object_seed(seed, oid, 0), source=str(p), label_hash=_label_hash(p),
                                mesh_hash=_file_hash(p)))
    return specs


COMPANION_SUFFIXES = (".md", ".txt", ".mtl", ".png", ".jpg", ".jpeg", ".json", ".csv", ".npy",
                      ".license", ".yaml", ".yml")


def _is_companion(p: Path) -> bool:
    """Files that travel with meshes (labels, materials, textures, docs) and are not inputs."""
    name = p.name.lower()
    return ".labels." in name or name.startswith(".") or p.suffix.lower() in COMPANION_SUFFIXES


def _file_hash(path: Path) -> str:
    """The file's content hash (read in 1 MiB blocks); "" for a file that cannot be read (the mesh
    stage then reports it)."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
    except OSError:
        return ""
    return digest.hexdigest()[:16]


def _label_hash(mesh: Path) -> str:
    for suffix in (".labels.txt", ".labels.csv", ".labels.npy"):
        f = mesh.with_suffix(suffix)
        if f.is_file():
            return hashlib.sha256(f.read_bytes()).hexdigest()[:16]
    return ""


def _slug(s: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in s)[:80] or "mesh"


def _unique(oid: str, seen: set[str]) -> str:
    base, k = oid, 1
    while oid in seen:
        k += 1
        oid = f"{base}_{k}"
    seen.add(oid)
    return oid
