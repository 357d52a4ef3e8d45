"""Write the 11 vendored YCB scans (tests/data/ycb_meshes.npz, CC BY 4.0: tests/data/YCB_LICENSE.md)
back as OBJ files, unrepaired, as a user would bring them:

    python scripts/ycb_meshes.py OUT_DIR
    bigrasp predict OUT_DIR/*.obj --out out/ycb --grasp --simulate

Each file is named ycb_<number>_<name>.obj, the name ``bigrasp.grasp.masses`` looks its real mass
up by.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh

VENDORED = Path(__file__).resolve().parents[1] / "tests" / "data" / "ycb_meshes.npz"


def write_ycb_objs(folder: str | Path, source: str | Path = VENDORED) -> list[Path]:
    """The scans of ``source`` as ``folder/ycb_<name>.obj`` (vertices and faces as read), sorted."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    with np.load(source) as z:
        for name in sorted({k.split("/")[0] for k in z.files}):
            path = folder / f"ycb_{name}.obj"
            trimesh.Trimesh(z[f"{name}/vertices"], z[f"{name}/faces"], process=False).export(path)
            paths.append(path)
    return paths


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python scripts/ycb_meshes.py OUT_DIR")
    for p in write_ycb_objs(sys.argv[1]):
        print(p)
