"""Result tables: the paper's Table 1 (grasp success rate per category), ablation mean ± std, and a
dependency-free markdown/CSV writer (``DataFrame.to_markdown`` needs ``tabulate``, which we do not ship)."""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from bigrasp.errors import InputError
from bigrasp.objects.parts import CATEGORIES

TABLE1_METHODS: tuple[str, ...] = ("single-handed", "ours")
ABLATION_VARIANTS: tuple[str, ...] = tuple(f"baseline{i}" for i in range(1, 8)) + ("kmeans_contacts", "full")
NA_TEXT = "–"


def _ordered(found: Iterable[str], first: Sequence[str]) -> list[str]:
    """``first`` entries that occur, in that order, then the others in order of first appearance."""
    found = list(dict.fromkeys(found))
    return [n for n in first if n in found] + [n for n in found if n not in first]


def _require_keys(rows: list[dict], keys: Sequence[str], source: str) -> None:
    if not rows:
        raise InputError(source, "no rows")
    for i, row in enumerate(rows):
        missing = [k for k in keys if k not in row]
        if missing:
            raise InputError(source, f"row {i} lacks {', '.join(missing)}")


def success_table(rows: list[dict], categories: Sequence[str] = CATEGORIES) -> pd.DataFrame:
    """Table 1 of the paper: grasp success rate in [0, 1] per method (rows) and category (columns).

    ``rows`` are per-grasp results ``{"method", "category", "success"}``. Rows are ordered
    "single-handed", "ours", then any other method in order of appearance. The "mean" column is the
    unweighted mean over the categories a method was tested on (the paper's 92.5 % = mean of its
    eight per-category rates), not the pooled rate over grasps; a category with no grasps is NaN.
    """
    _require_keys(rows, ("method", "category", "success"), "success rows")
    frame = pd.DataFrame(rows, columns=["method", "category", "success"])
    unknown = sorted(set(frame["category"]) - set(categories))
    if unknown:
        raise InputError("success rows", f"unknown categories {unknown}; expected {list(categories)}")
    frame["success"] = frame["success"].astype(float)
    if not frame["success"].isin([0.0, 1.0]).all():
        raise InputError("success rows", "success must be a bool or 0/1")
    rates = frame.pivot_table(index="method", columns="category", values="success", aggfunc="mean")
    table = rates.reindex(index=_ordered(frame["method"], TABLE1_METHODS), columns=list(categories))
    table["mean"] = table.mean(axis=1, skipna=True)
    table.index.name, table.columns.name = "method", None
    return table


def ablation_table(rows: list[dict], metrics: Sequence[str] | None = None) -> pd.DataFrame:
    """Mean and sample standard deviation (ddof=1) over seeds of each metric, one row per variant.

    ``rows`` are ``{"variant", "seed", <metric>: value, ...}``; ``metrics`` defaults to every other
    key. Columns are ``<metric>_mean``, ``<metric>_std`` per metric, then ``n_seeds``. The std of a
    single seed is NaN (undefined), not 0. Variants are ordered baseline1..baseline7, full, others.
    """
    _require_keys(rows, ("variant", "seed"), "ablation rows")
    frame = pd.DataFrame(rows)
    if frame.duplicated(["variant", "seed"]).any():
        raise InputError("ablation rows", "a (variant, seed) pair occurs twice")
    names = list(metrics) if metrics is not None else [c for c in frame.columns if c not in ("variant", "seed")]
    missing = [m for m in names if m not in frame.columns]
    if missing or not names:
        raise InputError("ablation rows", f"no metric columns {missing}" if missing else "no metric columns")
    grouped = frame.groupby("variant", sort=False)[names].agg(["mean", "std"])
    grouped.columns = [f"{metric}_{stat}" for metric, stat in grouped.columns]
    grouped["n_seeds"] = frame.groupby("variant", sort=False)["seed"].nunique()
    table = grouped.reindex(_ordered(frame["variant"], ABLATION_VARIANTS))
    table.index.name = "variant"
    return table


def mean_std_display(table: pd.DataFrame, fmt: str = "{:.3f}") -> pd.DataFrame:
    """Fold each ``<m>_mean``/``<m>_std`` column pair of :func:`ablation_table` into one ``"m ± s"`` text column."""
    out = pd.DataFrame(index=table.index)
    for col in table.columns:
        if col.endswith("_mean"):
            base = col[: -len("_mean")]
            std = table.get(f"{base}_std", pd.Series(np.nan, index=table.index))
            out[base] = [_mean_std_text(m, s, fmt) for m, s in zip(table[col], std)]
        elif not col.endswith("_std"):
            out[col] = table[col]
    return out


def _mean_std_text(mean: float, std: float, fmt: str) -> str:
    if _is_missing(mean):
        return NA_TEXT
    return fmt.format(mean) if _is_missing(std) else f"{fmt.format(mean)} ± {fmt.format(std)}"


def _is_missing(value) -> bool:
    return value is None or (pd.api.types.is_scalar(value) and bool(pd.isna(value)))


def format_cell(value, fmt: str | Callable[[float], str] = "{:.3f}") -> str:
    """Text of one table cell: floats through ``fmt``, NaN/None as a dash, ``|`` and newlines escaped."""
    if _is_missing(value):
        return NA_TEXT
    if isinstance(value, (float, np.floating)):
        text = fmt(float(value)) if callable(fmt) else fmt.format(float(value))
    else:
        text = str(value)
    return text.replace("|", "\\|").replace("\r", " ").replace("\n", " ")


def to_markdown_table(df: pd.DataFrame, fmt: str | Callable[[float], str] = "{:.3f}",
                      index: bool = True) -> str:
    """A GitHub-flavoured markdown table of ``df`` (numbers right-aligned), without ``tabulate``."""
    header = [str(c) for c in df.columns]
    numeric = [pd.api.types.is_numeric_dtype(df[c]) for c in df.columns]
    body = [[format_cell(v, fmt) for v in row] for row in df.itertuples(index=False, name=None)]
    if index:
        header = [str(df.index.name or "")] + header
        numeric = [False] + numeric
        body = [[format_cell(i, fmt)] + row for i, row in zip(df.index, body)]
    widths = [max([3, len(h)] + [len(r[j]) for r in body]) for j, h in enumerate(header)]

    def line(cells: list[str]) -> str:
        padded = [c.rjust(w) if num else c.ljust(w) for c, w, num in zip(cells, widths, numeric)]
        return "| " + " | ".join(padded) + " |"

    rule = "|" + "|".join(("-" * (w + 1) + ":") if num else ("-" * (w + 2)) for w, num in zip(widths, numeric)) + "|"
    return "\n".join([line(header), rule] + [line(r) for r in body]) + "\n"


def write_table_csv(df: pd.DataFrame, path, index: bool = True) -> Path:
    """Write ``df`` as CSV (full float precision, empty cells for NaN), creating parent folders."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(path, index=index)
    return path
