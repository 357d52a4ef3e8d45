from __future__ import annotations
from dataclasses import dataclass
import numpy as np

@dataclass
class HandGrasp:
    side: str                      # "right" | "left"
    position: np.ndarray           # (3,) palm/base link world position, metres (object mesh frame)
    quaternion: np.ndarray         # (4,) xyzw base orientation (PyBullet order)
    joints: np.ndarray             # (J,) joint angles in radians, in hand_joint_names(side) order
    energy: float = float("nan")
    contact_points: np.ndarray | None = None   # (k,3) hand contact points on the object (metres)
    contact_normals: np.ndarray | None = None  # (k,3) inward object normals at those points
    penetration: float = float("nan")          # m, the deepest collision sphere inside the object (or table)
    family: str = "wrap"                       # the candidate family: "wrap" (the main batch), "bar" or "pinch"
    contact_links: list[str] | None = None     # the hand link of each contact point, where known (seated candidates)
    # per contact, the cosine between the way its hand point moves as its finger closes and the inward
    # normal there (> 0: the grip presses it on; < 0: closing draws the link off); NaN on the palm
    contact_push: np.ndarray | None = None
    seed: int | None = None                    # the optimiser seed of the batch it came from (opt.seed + k for fresh batches)
