"""Per-object metric rows → the summary metrics logged for a run (overall and per category)."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from bigrasp.metrics import category_table

SUMMARY_KEYS = ("bcacr", "bcacr_before_refinement", "balance_distance", "balance_before", "balance_after",
                "balance_contacts", "balance_ok", "balance_pair", "balance_pair_ok", "hand_sized", "precision",
                "recall", "iou", "refine_iterations", "predict_s", "fallback", "failed")
PER_CATEGORY_KEYS = ("bcacr", "balance_distance", "balance_ok", "balance_pair_ok", "iou", "precision", "recall")


def summarise_rows(rows: Sequence[dict]) -> tuple[dict[str, float], dict[str, float], pd.DataFrame]:
    """(``test/<metric>`` overall, ``test/<category>/<metric>``, the category table); NaNs are dropped."""
    table = category_table(rows)
    overall = table.loc["overall"]
    summary = {f"test/{k}": float(overall[k]) for k in SUMMARY_KEYS if k in overall and np.isfinite(overall[k])}
    for key in ("balance_ok", "balance_pair_ok", "fallback"):   # the output contacts', the pair's, fallbacks
        if key in overall and np.isfinite(overall[key]):
            summary[f"test/{key}_rate"] = float(overall[key])
    per_cat = {f"test/{cat}/{k}": float(table.loc[cat, k]) for cat in table.index if cat != "overall"
               for k in PER_CATEGORY_KEYS if k in table and np.isfinite(table.loc[cat, k])}
    return summary, per_cat, table
