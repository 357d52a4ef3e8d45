"""Sample the YCB scans into the small point clouds the tests vendor (tests/data/ycb_clouds.npz).

    python scripts/make_ycb_clouds.py FOLDER_WITH_THE_YCB_OBJS [OUT]

Each scan is read and repaired by bigrasp's own loader, sampled (2048 points, seed 0) and put in
the normalised frame (centre of mass at 0, radius 1, z up), as ``bigrasp predict`` does; the
arrays ``<name>/points``, ``<name>/normals`` and ``<name>/scale`` (metres per normalised unit) are
stored. The scans are the YCB Object and Model Set's (CC BY 4.0; tests/data/YCB_LICENSE.md).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from bigrasp.objects.frame import frame_from_mesh
from bigrasp.objects.mesh_io import load_mesh
from bigrasp.objects.sampling import sample_surface


def main(folder: str, out: str = "tests/data/ycb_clouds.npz") -> None:
    arrays = {}
    for path in sorted(Path(folder).rglob("ycb_*.obj")):
        loaded = load_mesh(path, units="m")
        sample = sample_surface(loaded.mesh, 2048, seed=0)
        frame = frame_from_mesh(loaded.mesh, sample.points)
        name = path.stem.removeprefix("ycb_")
        arrays[f"{name}/points"] = frame.to_normalised(sample.points).astype(np.float32)
        arrays[f"{name}/normals"] = sample.normals.astype(np.float32)
        arrays[f"{name}/scale"] = np.float64(frame.scale)
        print(name, f"scale {frame.scale:.3f} m")
    np.savez_compressed(out, **arrays)


if __name__ == "__main__":
    main(*sys.argv[1:])
