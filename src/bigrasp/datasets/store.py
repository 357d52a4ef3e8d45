"""Reading and writing a dataset folder: ``<id>.npz`` records and ``manifest.parquet``."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..errors import InputError
from ..records import ObjectRecord

MANIFEST = "manifest.parquet"
MANIFEST_COLUMNS = ["id", "category", "split", "source", "seed", "units", "n_points",
                    "n_right", "n_left", "annotated", "mesh_path", "record"]


@dataclass
class Dataset:
    root: Path
    manifest: pd.DataFrame

    def ids(self, split: str | None = None, categories: list[str] | None = None) -> list[str]:
        m = self.manifest
        if split:
            m = m[m["split"] == split]
        if categories:
            m = m[m["category"].isin(categories)]
        return list(m["id"])

    def record(self, object_id: str) -> ObjectRecord:
        return ObjectRecord.load(self.root / f"{object_id}.npz")

    def records_by_id(self, ids) -> list[ObjectRecord]:
        known = set(self.manifest["id"])
        missing = [i for i in ids if i not in known]
        if missing:
            raise InputError(self.root, f"objects not in the dataset: {missing[:5]}")
        return [self.record(i) for i in ids]

    def records(self, split: str | None = None, categories: list[str] | None = None) -> list[ObjectRecord]:
        return [self.record(i) for i in self.ids(split, categories)]


def records_fingerprint(root: str | Path, ids) -> str:
    """A 16-hex-digit hash of the records of ``ids`` alone (their ids and ``<id>.npz`` bytes; numpy
    writes a fixed zip timestamp, so rewriting the same arrays keeps it): what a stage that reads
    those records depends on. Objects added to another split leave it unchanged."""
    root, h = Path(root), hashlib.sha256()
    for oid in sorted(ids):
        path = root / f"{oid}.npz"
        if not path.is_file():
            raise InputError(path, "record missing: rebuild the dataset (`bigrasp prepare`)")
        h.update(f"{oid}\n".encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def write_manifest(root: Path, rows: list[dict]) -> Path:
    df = pd.DataFrame(rows, columns=MANIFEST_COLUMNS)
    path = Path(root) / MANIFEST
    tmp = path.with_suffix(".tmp.parquet")
    df.to_parquet(tmp, index=False)
    tmp.replace(path)
    return path


def load_manifest(root: str | Path) -> pd.DataFrame:
    path = Path(root) / MANIFEST
    if not path.is_file():
        raise InputError(root, f"no {MANIFEST}: not a bigrasp dataset (run `bigrasp prepare`)")
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several unrelated types for a corrupt file
        raise InputError(path, f"unreadable manifest ({type(exc).__name__})") from exc
    missing = [c for c in ("id", "category", "split") if c not in df.columns]
    if missing:
        raise InputError(path, f"manifest lacks columns {missing}")
    return df


def load_dataset(root: str | Path) -> Dataset:
    root = Path(root)
    return Dataset(root=root, manifest=load_manifest(root))
