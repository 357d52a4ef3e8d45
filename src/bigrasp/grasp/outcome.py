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
