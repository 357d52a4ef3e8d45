"""Compare convex decompositions (VHACD, CoACD) of object meshes as the lift test uses them.

For each mesh and each method the decomposition is run through ``bigrasp.sim.object_body`` (the
library's own code path, no cache) and measured:

* ``hulls``, ``time_s``: number of convex hulls and wall time of the decomposition;
* ``vol_added_pct``: 100 * (volume of the union of the hulls / mesh volume - 1). The union is an
  exact ``manifold3d`` boolean; the mesh volume is exact for a watertight mesh (after merging
  vertices by position), else the signed volume of the open surface (marked ``~`` in the table);
* ``vol_outside_pct``: 100 * volume(union minus mesh) / mesh volume, exact booleans, watertight
  meshes only: the collision shape that is not object (``vol_added`` nets out what is missing);
* ``stickout_p95_mm``, ``stickout_max_mm``: 4000 points sampled uniformly on the union's surface;
  for each, the distance to the nearest point of the mesh surface, counted when the point lies in
  front of that nearest face (outside the object) and 0 otherwise: how far the collision shape
  sticks out of the real surface (filled handle loops, bridged gaps, thickened walls);
* ``holes_open``: through-holes found from the mesh alone (handle loops, a wrench's hanging hole):
  grid points (32 along the longest side) outside the mesh from which, for one of 25 axis
  directions, both rays along the axis leave the object while 8 rays in the plane across it all hit
  it. Connected groups of such points whose largest clearance to the surface is >= 3 mm are holes;
  a hole stays open when its centre (the point of largest clearance) is outside every hull.
  ``k/n`` open, ``n/a`` when the mesh has none;
* ``hole_filled_pct``: the share of all hole points with >= 2 mm clearance that lie inside a hull.

Usage (from the repository root; one thread for CoACD):

    OMP_NUM_THREADS=1 .venv/bin/python scripts/compare_decompositions.py --out /tmp/decomp

``--generated mug:3,kettle:0`` and ``--ycb mug/ycb_025_mug.obj`` choose the meshes; ``--method``
(repeatable) the decompositions, ``vhacd:RESOLUTION:CONCAVITY`` or
``coacd:THRESHOLD[:PREPROCESS_RESOLUTION[:PREPROCESS]]``. Writes ``decompositions.csv`` and
``decompositions.md`` to ``--out``.
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")   # before CoACD's OpenMP runtime loads

import argparse
import csv
import logging
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import trimesh

from bigrasp.sim.object_body import ObjectBodyConfig, _decompose

YCB_ROOT = None   # a folder of YCB scans (Calli et al. 2015), e.g. the elpis-lab/ycb_dataset meshes
GENERATED = "mug:0,mug:3,pan:0,kitchen_pot:1,kettle:1,tool:0"
YCB = ("mug/ycb_025_mug.obj,kettle_pitcher/ycb_019_pitcher_base.obj,other/ycb_024_bowl.obj,"
       "tool/ycb_042_adjustable_wrench.obj")
METHODS = ("vhacd:400000:0.001", "coacd:0.05")
FIELDS = ["mesh", "method", "hulls", "time_s", "vol_added_pct", "vol_outside_pct", "stickout_p95_mm",
          "stickout_max_mm", "holes_open", "hole_filled_pct", "mesh_watertight", "fallback"]


# --- meshes -------------------------------------------------------------------------------------

def generated_meshes(specs: str, folder: Path) -> list[tuple[str, Path]]:
    """The project's generated objects (``generate_object(category, seed)``) written as OBJ."""
    from bigrasp.objects.families import STYLE_PARAMS, generate_object
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for spec in filter(None, specs.split(",")):
        cat, seed = spec.split(":")
        obj = generate_object(cat, int(seed))
        path = folder / f"{obj.name}.obj"
        obj.mesh.export(path)
        style = obj.params[STYLE_PARAMS[cat]]
        out.append((f"{obj.name} ({style if isinstance(style, str) else f'{STYLE_PARAMS[cat]} {style:g}'})", path))
    return out


def ycb_meshes(specs: str, root: Path) -> list[tuple[str, Path]]:
    if root is None:
        return []
    return [(Path(s).stem, root / s) for s in filter(None, specs.split(",")) if (root / s).is_file()]


def load_surface(path: Path) -> trimesh.Trimesh:
    """The mesh with vertices merged by position (a scan's UV seams would otherwise split it)."""
    loaded = trimesh.load(path, force="mesh", process=False)
    return trimesh.Trimesh(np.asarray(loaded.vertices), np.asarray(loaded.faces), process=True)


# --- methods ------------------------------------------------------------------------------------

def method_config(spec: str) -> ObjectBodyConfig:
    name, *args = spec.split(":")
    if name == "vhacd":
        res, conc = args
        return ObjectBodyConfig(decomposition="vhacd", vhacd_resolution=int(res), vhacd_concavity=float(conc))
    if name == "coacd":
        cfg = ObjectBodyConfig(decomposition="coacd", coacd_threshold=float(args[0]))
        if len(args) > 1:
            cfg = replace(cfg, coacd_preprocess_resolution=int(args[1]))
        if len(args) > 2:
            cfg = replace(cfg, coacd_preprocess=args[2])
        return cfg
    raise SystemExit(f"unknown method spec {spec!r}")


# --- geometry helpers ---------------------------------------------------------------------------

def _manifold(mesh: trimesh.Trimesh):
    import manifold3d as mf
    return mf.Manifold(mf.Mesh(vert_properties=np.asarray(mesh.vertices, np.float32),
                               tri_verts=np.asarray(mesh.faces, np.uint32)))


def _trimesh(man) -> trimesh.Trimesh:
    m = man.to_mesh()
    return trimesh.Trimesh(np.asarray(m.vert_properties)[:, :3], np.asarray(m.tri_verts), process=False)


def union_of(hulls: list[trimesh.Trimesh]):
    import manifold3d as mf
    return mf.Manifold.batch_boolean([_manifold(h) for h in hulls], mf.OpType.Add)


def inside_any_hull(points: np.ndarray, hulls: list[trimesh.Trimesh], tol: float = 1e-6) -> np.ndarray:
    inside = np.zeros(len(points), bool)
    for h in hulls:
        n = h.face_normals
        off = np.einsum("ij,ij->i", n, h.triangles[:, 0])
        inside |= (points @ n.T - off <= tol).all(axis=1)
    return inside


def stickout(union_mesh: trimesh.Trimesh, mesh: trimesh.Trimesh, n: int = 4000, seed: int = 0) -> np.ndarray:
    """Distance (m) of points on the union's surface outside the mesh to the mesh surface; 0 inside."""
    pts, _ = trimesh.sample.sample_surface(union_mesh, n, seed=seed)
    closest, dist, tri = trimesh.proximity.closest_point(mesh, pts)
    outside = np.einsum("ij,ij->i", pts - closest, mesh.face_normals[tri]) > 0
    return np.where(outside, dist, 0.0)


def _rays_hit(client: int, starts: np.ndarray, ends: np.ndarray, chunk: int = 8000) -> np.ndarray:
    import pybullet as p
    hit = np.zeros(len(starts), bool)
    for i in range(0, len(starts), chunk):
        res = p.rayTestBatch(starts[i:i + chunk].tolist(), ends[i:i + chunk].tolist(), physicsClientId=client)
        hit[i:i + chunk] = [r[0] >= 0 for r in res]
    return hit


def _directions() -> np.ndarray:
    """25 axis directions (one per line): 8 horizontal, vertical, 16 at +-45 degrees elevation."""
    dirs = [[np.cos(a), np.sin(a), 0.0] for a in np.arange(8) * np.pi / 8]
    dirs.append([0.0, 0.0, 1.0])
    for a in np.arange(8) * np.pi / 4:
        dirs.append([np.cos(a) / np.sqrt(2), np.sin(a) / np.sqrt(2), 1 / np.sqrt(2)])
    return np.asarray(dirs)


def find_holes(mesh: trimesh.Trimesh, n_grid: int = 32, min_clearance: float = 0.003):
    """Through-holes of ``mesh``: (points (n, 3), clearance (n,), labels (n,), centres [(k, 3)])."""
    import pybullet as p
    from scipy import ndimage
    lo, hi = mesh.bounds
    pitch = float((hi - lo).max()) / n_grid
    axes = [np.arange(lo[i] + 0.5 * pitch, hi[i], pitch) for i in range(3)]
    idx = np.stack(np.meshgrid(*[np.arange(len(a)) for a in axes], indexing="ij"), -1).reshape(-1, 3)
    grid = np.stack([axes[i][idx[:, i]] for i in range(3)], -1)
    far = 2.0 * float(np.linalg.norm(hi - lo))
    reach = float((hi - lo).max())
    client = p.connect(p.DIRECT)
    try:
        shape = p.createCollisionShape(p.GEOM_MESH, vertices=mesh.vertices.tolist(),
                                       indices=mesh.faces.reshape(-1).astype(int).tolist(),
                                       flags=p.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=client)
        p.createMultiBody(0, shape, physicsClientId=client)
        through = np.zeros(len(grid), bool)
        for d in _directions():
            cand = np.flatnonzero(~through)
            if not len(cand):
                break
            q = grid[cand]
            free = ~_rays_hit(client, q, q + far * d) & ~_rays_hit(client, q, q - far * d)
            q, cand = q[free], cand[free]
            if not len(q):
                continue
            u = np.cross(d, [1.0, 0, 0] if abs(d[0]) < 0.9 else [0, 1.0, 0])
            u /= np.linalg.norm(u)
            v = np.cross(d, u)
            enclosed = np.ones(len(q), bool)
            for a in np.arange(8) * np.pi / 4:
                w = np.cos(a) * u + np.sin(a) * v
                sub = np.flatnonzero(enclosed)
                enclosed[sub] = _rays_hit(client, q[sub], q[sub] + reach * w)
            through[cand[enclosed]] = True
    finally:
        p.disconnect(client)
    pts = grid[through]
    if not len(pts):
        return pts, np.zeros(0), np.zeros(0, int), []
    _, clearance, _ = trimesh.proximity.closest_point(mesh, pts)
    vol = np.zeros([len(a) for a in axes], bool)
    vol[tuple(idx[through].T)] = True
    labels_vol, n = ndimage.label(vol, structure=np.ones((3, 3, 3)))
    labels = labels_vol[tuple(idx[through].T)]
    centres = []
    for k in range(1, n + 1):
        sel = labels == k
        if clearance[sel].max() >= min_clearance:
            centres.append(pts[sel][np.argmax(clearance[sel])])
    return pts, clearance, labels, centres


# --- one measurement ----------------------------------------------------------------------------

def measure(label: str, path: Path, spec: str, holes, mesh: trimesh.Trimesh) -> dict:
    cfg = method_config(spec)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        hulls, method = _decompose(path, Path(tmp), cfg)
        elapsed = time.perf_counter() - t0
    union = union_of(hulls)
    union_mesh = _trimesh(union)
    watertight = mesh.is_watertight
    v_mesh = abs(float(mesh.volume))
    row = {"mesh": label, "method": spec, "hulls": len(hulls), "time_s": round(elapsed, 1),
           "vol_added_pct": round(100 * (union.volume() / v_mesh - 1), 1), "mesh_watertight": watertight,
           "fallback": method != cfg.decomposition}
    row["vol_outside_pct"] = ""
    if watertight:
        try:
            outside = (union - _manifold(mesh)).volume()
            row["vol_outside_pct"] = round(100 * outside / v_mesh, 1)
        except Exception as exc:   # manifold3d refuses the mesh: leave it blank
            logging.warning("no boolean for %s: %s", label, exc)
    s = stickout(union_mesh, mesh) * 1000
    row["stickout_p95_mm"] = round(float(np.percentile(s, 95)), 1)
    row["stickout_max_mm"] = round(float(s.max()), 1)
    pts, clearance, _, centres = holes
    if centres:
        open_ = ~inside_any_hull(np.asarray(centres), hulls)
        row["holes_open"] = f"{int(open_.sum())}/{len(centres)}"
        deep = pts[clearance >= 0.002]
        row["hole_filled_pct"] = round(100 * float(inside_any_hull(deep, hulls).mean()), 0) if len(deep) else ""
    else:
        row["holes_open"], row["hole_filled_pct"] = "n/a", ""
    return row


def markdown(rows: list[dict]) -> str:
    cols = ["mesh", "method", "hulls", "time_s", "vol_added_pct", "vol_outside_pct", "stickout_p95_mm",
            "stickout_max_mm", "holes_open", "hole_filled_pct"]
    head = ["mesh", "method", "hulls", "time (s)", "volume added (%)", "volume outside (%)",
            "stick-out p95 (mm)", "stick-out max (mm)", "holes open", "hole filled (%)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        vals = [str(r[c]) for c in cols]
        if not r["mesh_watertight"]:
            vals[4] = "~" + vals[4]
        if r["fallback"]:
            vals[1] += " (fell back to the convex hull)"
        lines.append("| " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--generated", default=GENERATED, help="category:seed,... ('' for none)")
    ap.add_argument("--ycb", default=YCB, help=f"paths under --ycb-root ('' for none); default: {YCB}")
    ap.add_argument("--ycb-root", type=Path, default=YCB_ROOT)
    ap.add_argument("--method", action="append", help=f"decomposition spec (repeatable); default {METHODS}")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    methods = args.method or list(METHODS)
    for spec in methods:
        method_config(spec).validate()
    args.out.mkdir(parents=True, exist_ok=True)
    meshes = generated_meshes(args.generated, args.out / "meshes") + ycb_meshes(args.ycb, args.ycb_root)
    rows = []
    for label, path in meshes:
        mesh = load_surface(path)
        t0 = time.perf_counter()
        holes = find_holes(mesh)
        print(f"{label}: {len(holes[3])} hole(s) found in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
        for spec in methods:
            row = measure(label, path, spec, holes, mesh)
            rows.append(row)
            print(row, file=sys.stderr, flush=True)
        with open(args.out / "decompositions.csv", "w", newline="") as f:     # after each mesh
            w = csv.DictWriter(f, FIELDS)
            w.writeheader()
            w.writerows(rows)
        (args.out / "decompositions.md").write_text(markdown(rows))
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
