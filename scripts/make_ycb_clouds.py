"""Pack the YCB scans into the small files the tests vendor: tests/data/ycb_meshes.npz (each scan's
vertices and faces as read, unrepaired) and tests/data/ycb_clouds.npz (sampled point clouds).

    python scripts/make_ycb_clouds.py FOLDER_WITH_THE_YCB_OBJS [OUT_CLOUDS] [OUT_MESHES]

Each scan is read and repaired by bigrasp's own loader, sampled (2048 points, seed 0) and put in
the normalised frame (centre of mass at 0, radius 1, z up), as ``bigrasp predict`` does; the
arrays ``<name>/points``, ``<name>/normals`` and ``<name>/scale`` (metres per normalised unit) are
stored. The scans are the YCB Object and Model Set's (CC BY 4.0; tests/data/YCB_LICENSE.md).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh

from bigrasp.objects.frame import frame_from_mesh
from bigrasp.objects.mesh_io import load_mesh
from bigrasp.objects.sampling import sample_surface


def main(folder: str, out: str = "tests/data/ycb_clouds.npz", meshes_out: str = "tests/data/ycb_meshes.npz") -> None:
    arrays, meshes = {}, {}
    for path in sorted(Path(folder).rglob("ycb_*.obj")):
        raw = trimesh.load(path, process=False, force="mesh")     # as the file has it: seams, loose pieces
        meshes[f"{path.stem.removeprefix('ycb_')}/vertices"] = np.asarray(raw.vertices, np.float32)
        meshes[f"{path.stem.removeprefix('ycb_')}/faces"] = np.asarray(raw.faces, np.uint32)
        loaded = load_mesh(path, units="m")
        sample = sample_surface(loaded.mesh, 2048, seed=0)
        frame = frame_from_mesh(loaded.mesh, sample.points)
        name = path.stem.removeprefix("ycb_")
        arrays[f"{name}/points"] = frame.to_normalised(sample.points).astype(np.float32)
        arrays[f"{name}/normals"] = sample.normals.astype(np.float32)
        arrays[f"{name}/scale"] = np.float64(frame.scale)
        print(name, f"scale {frame.scale:.3f} m")
    np.savez_compressed(out, **arrays)
    np.savez_compressed(meshes_out, **meshes)


if __name__ == "__main__":
    main(*sys.argv[1:])
