"""How far to trust a success rate: Wilson intervals and a paired exact test between two methods.

Table 1 at the quick profile rests on 16 grasps per method, and the lift test is chaotic: moving a
palm 5 mm flips some grasps (re-simulating the same 32 grasps with a different press gave 12, 14
and 16 successes). A rate without its interval invites reading noise as a result, so the grasp
report gives each method's pooled rate with a 95 % Wilson score interval (sound at small n and at
rates of 0 or 1, where the normal approximation gives zero width), and for "ours" against
"single-handed" the exact McNemar test on the objects both were tried on (a two-sided binomial test
on the discordant objects: those one method lifted and the other did not).
"""
from __future__ import annotations

import math

import pandas as pd
from scipy.stats import binomtest

from bigrasp.errors import InputError
from bigrasp.reporting.tables import _require_keys

Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion ``successes / n``, clipped to [0, 1]."""
    if n <= 0:
        raise InputError("success rows", f"an interval needs at least one trial, got n={n}")
    if not 0 <= successes <= n:
        raise InputError("success rows", f"successes {successes} outside [0, {n}]")
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _frame(rows: list[dict]) -> pd.DataFrame:
    _require_keys(rows, ("method", "object", "success"), "success rows")
    frame = pd.DataFrame(rows)[["method", "object", "success"]]
    frame["success"] = frame["success"].astype(bool)
    return frame


def success_summary(rows: list[dict]) -> pd.DataFrame:
    """Per method: grasps ``n``, ``successes``, pooled ``rate`` and its 95 % Wilson interval
    (``ci_low``, ``ci_high``). Rows are per-grasp ``{"method", "object", "success"}``."""
    frame = _frame(rows)
    out = []
    for method, g in frame.groupby("method", sort=False):
        k, n = int(g["success"].sum()), len(g)
        lo, hi = wilson_interval(k, n)
        out.append({"method": method, "n": n, "successes": k, "rate": k / n, "ci_low": lo, "ci_high": hi})
    return pd.DataFrame(out).set_index("method")


def paired_comparison(rows: list[dict], a: str, b: str) -> dict:
    """Method ``a`` against ``b`` on the objects both were tried on: how many only ``a`` lifted,
    only ``b`` lifted, both, neither, and the exact two-sided McNemar p-value (1.0 with no
    discordant object)."""
    frame = _frame(rows)
    wide = frame[frame["method"].isin([a, b])].pivot_table(index="object", columns="method", values="success",
                                                          aggfunc="first")
    if a not in wide or b not in wide:
        raise InputError("success rows", f"no objects tried with both {a!r} and {b!r}")
    wide = wide.dropna().astype(bool)
    only_a, only_b = int((wide[a] & ~wide[b]).sum()), int((~wide[a] & wide[b]).sum())
    both, neither = int((wide[a] & wide[b]).sum()), int((~wide[a] & ~wide[b]).sum())
    discordant = only_a + only_b
    p = float(binomtest(only_a, discordant, 0.5).pvalue) if discordant else 1.0
    return {"a": a, "b": b, "objects": len(wide), f"only_{a}": only_a, f"only_{b}": only_b,
            "both": both, "neither": neither, "mcnemar_p": p}


def success_markdown(summary: pd.DataFrame, paired: dict | list[dict] | None = None) -> str:
    """The summary as markdown lines: ``rate [ci_low, ci_high] (k/n)`` per method, then each paired
    test (one ``paired_comparison`` result or a list of them)."""
    lines = ["| method | success | 95 % interval (Wilson) | grasps |", "|---|---:|---:|---:|"]
    for method, r in summary.iterrows():
        lines.append(f"| {method} | {r['rate']:.0%} | [{r['ci_low']:.0%}, {r['ci_high']:.0%}] "
                     f"| {int(r['successes'])}/{int(r['n'])} |")
    for i, pair in enumerate([paired] if isinstance(paired, dict) else (paired or [])):
        a, b = pair["a"], pair["b"]
        lines += [""] if i == 0 else []
        lines += [f"Paired on {pair['objects']} objects: only {a} lifted {pair[f'only_{a}']}, only {b} "
                  f"{pair[f'only_{b}']}, both {pair['both']}, neither {pair['neither']}; exact McNemar "
                  f"p = {pair['mcnemar_p']:.3g}."]
    return "\n".join(lines)
