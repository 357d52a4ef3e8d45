"""Does the grasp-selection metric predict the lift? Its AUC against the lift outcome, and the Q1
distribution of the chosen grasps.

The selection metric (``grasp.study.pairing_grip``, the normal force the optimiser's contacts need
to hold the weight, in weights) ranks a grasp higher the *smaller* it is, so its score here is
-grip (inf, a grasp that cannot hold, scores lowest). The AUC is the probability that a grasp that
lifted scores higher than one that did not (ties count a half): 0.5 is chance, 1 a perfect ranking.
With perturbed repeats (``lift_rate``) the outcome is lift_rate >= 0.5, the jittered lift rate;
without, the single lift.
"""
from __future__ import annotations

import math

import numpy as np


def auc(scores, positives) -> float:
    """Mann-Whitney AUC of ``scores`` for the boolean ``positives``; NaN without both classes."""
    s = np.asarray(scores, float)
    y = np.asarray(positives, bool)
    pos, neg = s[y], s[~y]
    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    greater = (pos[:, None] > neg[None, :]).sum()
    ties = (pos[:, None] == neg[None, :]).sum()
    return float((greater + 0.5 * ties) / (len(pos) * len(neg)))


def _outcome(row: dict) -> bool:
    rate = row.get("lift_rate")
    if rate is not None and not (isinstance(rate, float) and math.isnan(rate)):
        return float(rate) >= 0.5
    return bool(row.get("success"))


def selection_metrics(rows: list[dict], name=str) -> dict[str, float]:
    """``sim/selection_auc`` (-grip_required against the jittered lift rate, all trials with the
    metric) and per method ``sim/q1_positive_rate_<method>`` (the share of chosen grasps whose
    optimiser contacts have Q1 > 0) and ``sim/selection_auc_<method>``, ``<method>`` as ``name``
    writes it, and ``sim/thumb_opposed_rate_<method>`` (the share whose every hand's thumb opposes
    another of its parts)."""
    out: dict[str, float] = {}
    scored = [r for r in rows if r.get("grip_required") is not None]
    if scored:
        out["sim/selection_auc"] = auc([-float(r["grip_required"]) for r in scored], [_outcome(r) for r in scored])
    for method in sorted({r["method"] for r in rows}):
        mine = [r for r in rows if r["method"] == method]
        q1 = [float(r["q1_opt"]) for r in mine if r.get("q1_opt") is not None]
        if q1:
            out[f"sim/q1_positive_rate_{name(method)}"] = float(np.mean(np.asarray(q1) > 0))
        opposed = [bool(r["thumb_opposed"]) for r in mine if r.get("thumb_opposed") is not None]
        if opposed:     # every hand's thumb against another of its parts (sim.placement.thumb_opposed)
            out[f"sim/thumb_opposed_rate_{name(method)}"] = float(np.mean(opposed))
        s = [r for r in mine if r.get("grip_required") is not None]
        if s:
            out[f"sim/selection_auc_{name(method)}"] = auc([-float(r["grip_required"]) for r in s], [_outcome(r) for r in s])
    return out
