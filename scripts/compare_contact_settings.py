"""Output-contact balance and precision of contact settings on one split of the default data.

    python scripts/compare_contact_settings.py SPLIT [CORE,REACH ...] [--model REF] [--data DIR] [--no-keep-right]

SPLIT: train, val or test. Each CORE,REACH (metres, e.g. 0.02,0.04) runs the trained model with
``inference.contacts.method=patch`` and those radii; ``kmeans`` runs the paper's K-means contacts.
Prints, per setting, the share of objects whose output contacts are within w_r (overall and the
worst category), the refined pair's share, precision and BCACR. The contact radii of
``conf/inference/default.yaml`` were chosen with it on val and train (docs/contacts.md).
"""
from __future__ import annotations

import argparse
import copy

import pandas as pd

from bigrasp import tracking
from bigrasp.datasets.store import load_dataset
from bigrasp.evaluation import evaluate_record
from bigrasp.model_set import ModelSet


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("split")
    ap.add_argument("settings", nargs="*", default=["kmeans", "0.02,0.04"])
    ap.add_argument("--model", default=None)
    ap.add_argument("--data", default="data/default")
    ap.add_argument("--no-keep-right", action="store_true", help="let both hands move from the start")
    args = ap.parse_args()
    tracking.configure()
    base = ModelSet.load(tracking.download_model_set(args.model))
    recs = load_dataset(args.data).records(args.split)
    for setting in args.settings:
        ms = copy.deepcopy(base)
        ms.config.contacts.keep_right = not args.no_keep_right
        if setting == "kmeans":
            ms.config.contacts.method = "kmeans"
        else:
            ms.config.contacts.method = "patch"
            ms.config.contacts.core_radius_m, ms.config.contacts.reach_m = (float(x) for x in setting.split(","))
        df = pd.DataFrame([evaluate_record(ms, r)[0] for r in recs])
        worst = df.groupby("category").balance_ok.mean()
        print(f"{setting:>10s}: within w_r {int(df.balance_ok.sum())}/{len(df)} (worst {worst.idxmin()} "
              f"{worst.min():.2f}), pair {df.balance_pair_ok.mean():.3f}, precision {df.precision.mean():.3f}, "
              f"BCACR {df.bcacr.mean():.3f}")


if __name__ == "__main__":
    main()
