"""What the lift trials' physics looked like: the numbers that say whether Table 1 can be trusted
(start penetration, grip over weight, slip after the release, stability under perturbation,
agreement with MuJoCo), as metrics, a disagreement list and one picture of their distributions."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd


def _col(frame: pd.DataFrame, name: str) -> pd.Series:
    return pd.to_numeric(frame[name], errors="coerce") if name in frame else pd.Series(dtype=float)


def _rate(series: pd.Series) -> float | None:
    s = series.dropna()
    return float(s.astype(bool).mean()) if len(s) else None


def lift_physics_metrics(rows: list[dict]) -> dict[str, float]:
    """``sim/...`` metrics over the simulated trial rows (fractions in [0, 1] where they are rates):
    agreement of the single lift with its perturbed repeats' majority, PyBullet-MuJoCo agreement,
    the median and largest holding grip / weight of lifted grasps, the median vertical force of the
    hands over the weight at the end of a lifted hold (statics: about 1) and of their downward press
    after the release, the largest start penetration
    (mm), the infeasible share, the largest slip (mm) and turn (deg) after release of lifted grasps,
    and each method's disturbance-test rate. Keys whose inputs are absent are left out."""
    frame = pd.DataFrame([r for r in rows if "success" in r])
    if frame.empty:
        return {}
    out: dict[str, float] = {}
    lifted = frame[frame["success"].astype(bool)]
    def among(col, flag):   # the rate over the trials where neither side was infeasible
        if col not in frame or flag not in frame:
            return None
        keep = frame[flag].map(lambda v: v is True or v == 1.0)
        return _rate(frame.loc[keep, col])

    checks = {"sim/agreement_rate": _rate(frame["lift_agrees"]) if "lift_agrees" in frame else None,
              "sim/agreement_rate_feasible": among("lift_agrees", "repeats_feasible"),
              "sim/cross_sim_agreement": _rate(frame["sims_agree"]) if "sims_agree" in frame else None,
              "sim/cross_sim_agreement_feasible": among("sims_agree", "both_feasible"),
              "sim/infeasible_rate": float((frame.get("outcome") == "infeasible").mean()) if "outcome" in frame else None}
    grip = _col(lifted, "grip_hold_over_weight").dropna()
    if len(grip):
        checks["sim/grip_over_weight_median"] = float(grip.median())
        checks["sim/grip_over_weight_max"] = float(grip.max())
    support = _col(lifted, "held_support_over_weight").dropna()   # statics: ~1 where the hands carry it
    if len(support):
        checks["sim/held_support_median"] = float(support.median())
    press = _col(frame, "press_over_weight").dropna()
    if len(press):
        checks["sim/press_over_weight_median"] = float(press.median())
    pen = _col(frame, "start_penetration_mm").dropna()
    if len(pen):
        checks["sim/start_penetration_max_mm"] = float(pen.max())
        feasible = pen[frame.loc[pen.index, "outcome"] != "infeasible"] if "outcome" in frame else pen
        if len(feasible):
            checks["sim/start_penetration_max_feasible_mm"] = float(feasible.max())
    for key, col in (("sim/release_slip_max_mm", "release_slip_mm"), ("sim/release_turn_max_deg", "release_turn_deg")):
        v = _col(lifted, col).dropna()
        if len(v):
            checks[key] = float(v.max())
    out.update({k: v for k, v in checks.items() if v is not None})
    if "push_ok" in frame and frame["push_ok"].notna().any():
        for method, g in frame.groupby("method"):
            ok = g["push_ok"].map(lambda v: bool(v) if v is not None and v == v else False)
            out[f"sim/push_success_rate_{method}"] = float(ok.mean())
    return out


def cross_sim_disagreements(rows: list[dict]) -> pd.DataFrame:
    """The trials where PyBullet and MuJoCo disagree, with both outcomes."""
    cols = ["object", "category", "method", "outcome", "mujoco_outcome", "tilt_deg", "mujoco_tilt_deg",
            "lift_height", "mujoco_rise"]
    frame = pd.DataFrame([r for r in rows if r.get("sims_agree") is not None and not r["sims_agree"]])
    return frame.reindex(columns=cols) if not frame.empty else pd.DataFrame(columns=cols)


def save_lift_physics_picture(rows: list[dict], path: str | Path) -> Path | None:
    """Four histograms (start penetration, holding grip / weight, slip after release, tilt) of the
    simulated trials, lifted grasps in colour; None when no trial was simulated."""
    frame = pd.DataFrame([r for r in rows if "success" in r])
    if frame.empty:
        return None
    from matplotlib.figure import Figure
    fig = Figure(figsize=(11, 2.9))
    panels = (("start_penetration_mm", "start penetration (mm)", None),
              ("grip_hold_over_weight", "holding grip / weight", None),
              ("release_slip_mm", "slip after release (mm)", None),
              ("tilt_deg", "tilt from vertical (deg)", 15.0))
    ok = frame["success"].astype(bool)
    for k, (col, label, limit) in enumerate(panels):
        ax = fig.add_subplot(1, 4, k + 1)
        values = _col(frame, col)
        for mask, colour, name in ((ok, "tab:green", "lifted"), (~ok, "tab:gray", "failed")):
            v = values[mask].dropna().to_numpy()
            if len(v):
                ax.hist(v, bins=20, color=colour, alpha=0.7, label=name)
        if limit is not None:
            ax.axvline(limit, color="k", lw=0.8, ls="--")
        if col == "start_penetration_mm" and len(values.dropna()):
            ax.axvline(2.0, color="k", lw=0.8, ls="--")
        ax.set_xlabel(label)
        ax.set_yticks([])
    fig.axes[0].legend(fontsize=7)
    fig.suptitle(f"lift physics over {len(frame)} simulated trials", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


def lift_physics_markdown(metrics: dict[str, float]) -> str:
    """The metrics as a short markdown list for the run report."""
    if not metrics:
        return ""
    names = {"sim/agreement_rate": "single lift agrees with its perturbed repeats' majority",
             "sim/cross_sim_agreement": "PyBullet and MuJoCo agree",
             "sim/agreement_rate_feasible": "... of the trials feasible in every repeat",
             "sim/cross_sim_agreement_feasible": "... of the trials feasible in both simulators",
             "sim/infeasible_rate": "grasps infeasible (start penetration)",
             "sim/grip_over_weight_median": "holding grip / weight, median of lifted grasps",
             "sim/grip_over_weight_max": "holding grip / weight, largest of lifted grasps",
             "sim/held_support_median": "vertical force of the hands / weight at the end of the hold, median of lifted grasps (1: they carry it)",
             "sim/press_over_weight_median": "downward normal force of the hands / weight after the release, median (pressing the object into the ground)",
             "sim/start_penetration_max_mm": "deepest start penetration (mm)",
             "sim/start_penetration_max_feasible_mm": "deepest start penetration of feasible grasps (mm)",
             "sim/release_slip_max_mm": "largest slip after release of lifted grasps (mm)",
             "sim/release_turn_max_deg": "largest turn after release of lifted grasps (deg)"}
    lines = [f"- {names.get(k, k)}: {v:.3g}" for k, v in metrics.items() if np.isfinite(v)]
    return "Lift physics:\n\n" + "\n".join(lines)
