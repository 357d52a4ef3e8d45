"""Before/after picture and table of the output contacts' balance on the vendored YCB clouds.

    python scripts/ycb_contacts_figure.py [MODEL] [OUT.png]

MODEL: a model folder or registry reference (default: the champion that `bigrasp run` registers).
For each of the eleven scans in tests/data/ycb_clouds.npz it runs the trained method twice: with
the K-means contacts (``inference.contacts.method=kmeans``, the paper's reading) and with the
default hand-sized balanced sets (``patch``), prints the Eq. 7 balance of the two output centres
(w_r = 0.12) and draws five of them (right hand blue, left red; the gravity line through the
centre of mass black, the two centres' midpoint a green cross).
"""
from __future__ import annotations

import copy
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bigrasp import tracking  # noqa: E402
from bigrasp.inference import predict_object  # noqa: E402
from bigrasp.model_set import ModelSet  # noqa: E402

SHOWN = ("025_mug", "019_pitcher_base", "048_hammer", "035_power_drill", "043_phillips_screwdriver")
CLOUDS = Path(__file__).resolve().parents[1] / "tests" / "data" / "ycb_clouds.npz"


def main(model: str | None = None, out: str = "docs/pictures/ycb_balanced_contacts.png") -> None:
    tracking.configure()
    patch = ModelSet.load(tracking.download_model_set(model))
    kmeans = copy.deepcopy(patch)
    kmeans.config.contacts.method = "kmeans"
    with np.load(CLOUDS) as z:
        names = sorted({k.split("/")[0] for k in z.files})
        clouds = {n: (z[f"{n}/points"], z[f"{n}/normals"], float(z[f"{n}/scale"])) for n in names}
    preds = {}
    print(f"{'scan':28s} {'kmeans':>8s} {'patch':>8s}  (Eq. 7 of the output centres, w_r = 0.12)")
    for n, (p, normals, scale) in clouds.items():
        preds[n] = {tag: predict_object(ms, p, normals, scale=scale) for tag, ms in (("kmeans", kmeans), ("patch", patch))}
        print(f"{n:28s} {preds[n]['kmeans'].balance_distance:8.3f} {preds[n]['patch'].balance_distance:8.3f}")
    for tag in ("kmeans", "patch"):
        print(f"{tag}: {sum(preds[n][tag].balanced for n in names)}/{len(names)} within w_r")
    fig = plt.figure(figsize=(3.2 * len(SHOWN), 6.4))
    for row, tag in enumerate(("kmeans", "patch")):
        for col, n in enumerate(SHOWN):
            p = clouds[n][0]
            pred = preds[n][tag]
            c = pred.contacts
            ax = fig.add_subplot(2, len(SHOWN), row * len(SHOWN) + col + 1, projection="3d")
            ax.scatter(*p.T, s=0.6, c="0.8", depthshade=False)
            ax.scatter(*p[c.right_idx].T, s=2.5, c="tab:blue", depthshade=False)
            ax.scatter(*p[c.left_idx].T, s=2.5, c="tab:red", depthshade=False)
            mid = (c.left_center + c.right_center) / 2
            ax.plot([0, 0], [0, 0], [p[:, 2].min(), p[:, 2].max()], c="k", lw=1)
            ax.scatter(*mid, marker="x", s=60, c="tab:green", depthshade=False)
            ax.set_title(f"{n.split('_', 1)[1]} ({tag})\nbalance {pred.balance_distance:.3f} "
                         f"{'ok' if pred.balanced else '> w_r'}", fontsize=9)
            ax.set_box_aspect(np.ptp(p, axis=0))
            ax.view_init(elev=25, azim=-60)
            ax.set_axis_off()
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print("wrote", out)


if __name__ == "__main__":
    main(*sys.argv[1:])
