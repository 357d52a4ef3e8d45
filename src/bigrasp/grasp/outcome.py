"""A grasp trial's outcome in one line of words, for progress logs and the command line."""
from __future__ import annotations


def outcome_text(row: dict) -> str:
    """A trial's outcome in words: lifted or failed with the rise and tilt (or "optimised" when it
    was not simulated), and what the simulated check found, if it ran."""
    if "success" not in row:          # optimised only (no simulation)
        outcome = "optimised"
    else:
        outcome = (f"{'lifted' if row['success'] else 'failed'}: rose {100 * row['lift_height']:.1f} cm, "
                   f"tilt {row['tilt_deg']:.1f}°{', dropped' if row.get('dropped') else ''}")
    if row.get("verify_tried"):
        outcome += (f"; check {'passed' if row.get('verify_passed') else 'found none'} in "
                    f"{row['verify_tried']} pairing(s)")
    return outcome


def trial_line(row: dict, k: int, total: int, lifted: int, done: int) -> str:
    """One progress line of the grasp stage: the k-th trial of ``total`` to finish, its outcome,
    and how many of that method's ``done`` trials so far have lifted."""
    secs = sum(float(row.get(key) or 0.0) for key in ("opt_s", "verify_s", "sim_s"))
    tally = f"; {row['method']} {lifted}/{done} lifted so far" if "success" in row else ""
    return f"grasp {k}/{total}: {row['method']} {row['object']} {outcome_text(row)} ({secs:.0f} s){tally}"
