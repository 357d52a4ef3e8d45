"""Datasets on disk: one ``.npz`` per object plus ``manifest.parquet``; building and loading."""
from .config import DataConfig
from .store import load_dataset, load_manifest, Dataset

__all__ = ["DataConfig", "Dataset", "load_dataset", "load_manifest"]
