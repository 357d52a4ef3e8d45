"""How exact is the optimiser's distance to an object? ``MeshDistance`` and the sampled
approximation (512 samples with normals, the optimiser's surface) against trimesh's exact signed
distance, at points within ``--band`` of a mesh's surface; ``--region`` limits the report to points
whose x, y and z lie in a box (the handle of a mug, say).

    python scripts/measure_mesh_distance.py MESH [--band 0.01] [--n 4000] [--region x0 y0 z0 x1 y1 z1]
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch
import trimesh

from bigrasp.grasp.geometry import neighbour_table, signed_distance
from bigrasp.grasp.mesh_distance import MeshDistance


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mesh")
    ap.add_argument("--band", type=float, default=0.01, help="m off the surface the queries reach")
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--region", type=float, nargs=6, default=None)
    a = ap.parse_args()
    mesh = trimesh.load(a.mesh, force="mesh", process=True)
    if mesh.extents.max() > 5:                    # millimetres, as the YCB files are not: metres assumed otherwise
        mesh.apply_scale(0.001)
    rng = np.random.default_rng(0)
    surf, fid = trimesh.sample.sample_surface(mesh, a.n * 4, seed=1)
    q = surf + mesh.face_normals[fid] * rng.uniform(-a.band, a.band, (len(surf), 1))
    if a.region:
        lo, hi = np.array(a.region[:3]), np.array(a.region[3:])
        q = q[((q >= lo) & (q <= hi)).all(1)]
    q = q[: a.n]
    ref = -trimesh.proximity.signed_distance(mesh, q)          # trimesh: positive inside
    t = time.perf_counter()
    md = MeshDistance(mesh)
    build = time.perf_counter() - t
    t = time.perf_counter()
    exact = md.signed(q)
    query_s = time.perf_counter() - t
    pts, f = trimesh.sample.sample_surface(mesh, a.samples, seed=0)
    qt = torch.tensor(q[None], dtype=torch.float32)
    sampled = signed_distance(qt, torch.tensor(pts, dtype=torch.float32),
                              torch.tensor(mesh.face_normals[f], dtype=torch.float32), neighbour_table(pts))[0].numpy()
    print(f"{a.mesh}: {len(mesh.faces)} faces, {len(q)} queries within {1000 * a.band:.0f} mm, "
          f"inside {int((ref < 0).sum())}")
    for name, d in (("exact (MeshDistance)", exact), (f"sampled ({a.samples} samples)", sampled)):
        err = np.abs(d - ref)
        wrong = (np.sign(d) != np.sign(ref)) & (np.abs(ref) > 1e-4)
        print(f"  {name:24s} |error| median {1000 * np.median(err):.3f} mm, max {1000 * err.max():.2f} mm; "
              f"sign wrong {int(wrong.sum())}/{len(q)}; inside missed {int(((ref < 0) & (d >= 0)).sum())}")
    print(f"  MeshDistance: build {build:.2f} s, {1e6 * query_s / len(q):.1f} us per query")


if __name__ == "__main__":
    main()
