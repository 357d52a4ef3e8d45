"""CoACD in a process of its own: ``python -m bigrasp.sim.coacd_process MESH OUT.npz PARAMS_JSON``.

CoACD is a C++ library; on some meshes it crashes the process it runs in (a segmentation fault in
``lib_coacd.so``), which no Python ``except`` can catch. ``bigrasp.sim.object_body`` therefore runs
it here, in a child process, and treats a non-zero exit as a failed decomposition (it then falls
back to VHACD). Writes the hulls' vertex arrays as ``hull_000``, ``hull_001``, ... in OUT.npz.
"""
from __future__ import annotations

import json
import sys

import numpy as np
import trimesh


def decompose(mesh_path: str, params: dict) -> list[np.ndarray]:
    import coacd
    coacd.set_log_level("error")
    loaded = trimesh.load(mesh_path, force="mesh", process=False)
    # positions only: a scan's UV-seam duplicates would otherwise leave it non-manifold, and CoACD
    # would remesh it (coarsely) in its "auto" preprocessing
    mesh = trimesh.Trimesh(np.asarray(loaded.vertices), np.asarray(loaded.faces), process=True)
    if mesh.is_empty or len(mesh.vertices) < 4:
        return []
    parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), **params)
    return [np.asarray(v, dtype=float) for v, _ in parts if len(v) >= 4]


def main(argv: list[str]) -> int:
    mesh_path, out, params = argv[0], argv[1], json.loads(argv[2])
    hulls = decompose(mesh_path, params)
    np.savez(out, **{f"hull_{i:03d}": h for i, h in enumerate(hulls)})
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
