"""An interactive 3D view of grasp scenes in one self-contained HTML page (``grasps.html``).

Each scene is a trial's ``scene.glb`` (the object grey, the right hand orange, the left blue, the
target contacts as small spheres; ``bigrasp.hands.scene``). The page draws it on a ``<canvas>``
with a few dozen lines of inline JavaScript (flat-shaded triangles, far ones first, a light at the
eye), no library and no network: drag to turn the scene, scroll to zoom, double-click to reset.
Objects of more than ``max_faces`` faces are thinned for the page by clustering their vertices on
a grid (the shape stays; a scan of 100 000 faces would make a page of megabytes).
"""
from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np
import trimesh

from bigrasp.errors import InputError

MAX_FACES = 12000     # per geometry, after which its vertices are clustered


def cluster_vertices(vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) with vertices merged on a grid until at most about ``max_faces`` faces
    remain (faces that collapse are dropped); unchanged when there are fewer already."""
    v, f = np.asarray(vertices, float), np.asarray(faces, np.int64)
    extent = float(np.ptp(v, axis=0).max()) if len(v) else 0.0
    cells = 200
    while len(f) > max_faces and extent > 0 and cells >= 8:
        key = np.floor((v - v.min(0)) / (extent / cells)).astype(np.int64)
        _, inverse = np.unique(key, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        merged = np.zeros((inverse.max() + 1, 3))
        np.add.at(merged, inverse, v)
        merged /= np.bincount(inverse)[:, None]
        g = inverse[f]
        keep = (g[:, 0] != g[:, 1]) & (g[:, 1] != g[:, 2]) & (g[:, 0] != g[:, 2])
        v, f = merged, g[keep]
        cells = int(cells * 0.7)
    return v, f


def _colour(geom: trimesh.Trimesh) -> list[int]:
    try:
        c = np.asarray(geom.visual.face_colors)
        if len(c):
            return [int(x) for x in c[0][:3]]
    except (AttributeError, ValueError):
        pass
    return [190, 190, 190]


def scene_payload(glb: str | Path, max_faces: int = MAX_FACES) -> dict:
    """The meshes of one ``scene.glb`` in the world frame, centred, in tenths of a millimetre for
    a metre-scale scene: ``{"meshes": [{"c": rgb, "v": flat ints, "f": flat ints}], "radius": r}``."""
    path = Path(glb)
    if not path.is_file():
        raise InputError(path, "scene not found")
    try:
        scene = trimesh.load(path, force="scene")
    except Exception as exc:       # trimesh raises many types for a broken file
        raise InputError(path, f"not a readable glTF scene ({exc})") from exc
    parts = []
    for name in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[name]
        geom = scene.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        v = trimesh.transform_points(np.asarray(geom.vertices, float), transform)
        v, f = cluster_vertices(v, geom.faces, max_faces)
        parts.append((_colour(geom), v, f))
    if not parts:
        raise InputError(path, "scene has no triangle meshes")
    allv = np.concatenate([v for _, v, _ in parts])
    centre = 0.5 * (allv.min(0) + allv.max(0))
    unit = 1e-4 * max(float(np.ptp(allv, axis=0).max()), 1e-9) / 0.3   # ~3000 units over a 0.3 m scene
    meshes = [{"c": c, "v": np.round((v - centre) / unit).astype(int).ravel().tolist(),
               "f": np.asarray(f, int).ravel().tolist()} for c, v, f in parts]
    radius = float(np.linalg.norm(allv - centre, axis=1).max() / unit)
    return {"meshes": meshes, "radius": radius}


_SCRIPT = """
function bigraspView(canvas, data) {
  const ctx = canvas.getContext('2d');
  const tris = [];
  for (const m of data.meshes) {
    const v = m.v, f = m.f;
    for (let k = 0; k < f.length; k += 3) {
      const a = 3 * f[k], b = 3 * f[k + 1], c = 3 * f[k + 2];
      const p = [v[a], v[a + 1], v[a + 2], v[b], v[b + 1], v[b + 2], v[c], v[c + 1], v[c + 2]];
      const ux = p[3] - p[0], uy = p[4] - p[1], uz = p[5] - p[2];
      const wx = p[6] - p[0], wy = p[7] - p[1], wz = p[8] - p[2];
      let nx = uy * wz - uz * wy, ny = uz * wx - ux * wz, nz = ux * wy - uy * wx;
      const n = Math.hypot(nx, ny, nz) || 1;
      tris.push({p: p, n: [nx / n, ny / n, nz / n], c: m.c, z: 0});
    }
  }
  const view = {yaw: 0.6, pitch: 0.45, zoom: 1.0};
  const home = Object.assign({}, view);
  function draw() {
    const W = canvas.width, H = canvas.height;
    const s = view.zoom * 0.45 * Math.min(W, H) / data.radius;
    const cy = Math.cos(view.yaw), sy = Math.sin(view.yaw), cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
    // world z up; camera turns about z (yaw) then tilts down (pitch)
    const R = [cy, -sy, 0, sy * sp, cy * sp, cp, -sy * cp, -cy * cp, sp];
    const px = new Array(9);
    for (const t of tris) {
      let depth = 0;
      for (let i = 0; i < 3; i++) {
        const x = t.p[3 * i], y = t.p[3 * i + 1], z = t.p[3 * i + 2];
        px[3 * i] = R[0] * x + R[1] * y + R[2] * z;
        px[3 * i + 1] = R[3] * x + R[4] * y + R[5] * z;
        px[3 * i + 2] = R[6] * x + R[7] * y + R[8] * z;
        depth += px[3 * i + 2];
      }
      t.z = depth;
      t.q = [W / 2 + s * px[0], H / 2 - s * px[1], W / 2 + s * px[3], H / 2 - s * px[4], W / 2 + s * px[6], H / 2 - s * px[7]];
      const nz = R[6] * t.n[0] + R[7] * t.n[1] + R[8] * t.n[2];
      t.l = 0.3 + 0.7 * Math.abs(nz);
    }
    tris.sort((a, b) => b.z - a.z);
    ctx.fillStyle = '#ffffff';
    ctx.fillRect(0, 0, W, H);
    for (const t of tris) {
      const col = 'rgb(' + Math.round(t.c[0] * t.l) + ',' + Math.round(t.c[1] * t.l) + ',' + Math.round(t.c[2] * t.l) + ')';
      ctx.fillStyle = col;
      ctx.strokeStyle = col;
      ctx.beginPath();
      ctx.moveTo(t.q[0], t.q[1]);
      ctx.lineTo(t.q[2], t.q[3]);
      ctx.lineTo(t.q[4], t.q[5]);
      ctx.closePath();
      ctx.fill();
      ctx.stroke();
    }
  }
  let drag = null;
  canvas.addEventListener('mousedown', e => { drag = [e.clientX, e.clientY]; });
  window.addEventListener('mouseup', () => { drag = null; });
  canvas.addEventListener('mousemove', e => {
    if (!drag) return;
    view.yaw += 0.01 * (e.clientX - drag[0]);
    view.pitch = Math.max(-1.5, Math.min(1.5, view.pitch + 0.01 * (e.clientY - drag[1])));
    drag = [e.clientX, e.clientY];
    draw();
  });
  canvas.addEventListener('wheel', e => { e.preventDefault(); view.zoom *= Math.exp(-0.001 * e.deltaY); draw(); },
                          {passive: false});
  canvas.addEventListener('dblclick', () => { Object.assign(view, home); draw(); });
  draw();
}
"""


def write_scene_viewer(path: str | Path, scenes: dict[str, str | Path], title: str = "bigrasp grasps",
                       max_faces: int = MAX_FACES, size: tuple[int, int] = (560, 420)) -> Path:
    """One HTML page with an interactive view of each ``scenes`` entry (caption -> ``scene.glb``)."""
    if not scenes:
        raise InputError(path, "no scenes to show")
    blocks = []
    for k, (caption, glb) in enumerate(scenes.items()):
        data = json.dumps(scene_payload(glb, max_faces), separators=(",", ":"))
        blocks.append(f'<figure><canvas id="scene{k}" width="{size[0]}" height="{size[1]}"></canvas>'
                      f'<figcaption>{html.escape(caption)}</figcaption></figure>'
                      f'<script>bigraspView(document.getElementById("scene{k}"), {data});</script>')
    page = ("<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>" + html.escape(title) + "</title>"
            "<style>body{font-family:sans-serif;margin:1em}figure{display:inline-block;margin:0.5em}"
            "canvas{border:1px solid #ccc;cursor:grab}</style></head><body>"
            f"<h1>{html.escape(title)}</h1><p>Drag to turn a scene, scroll to zoom, double-click to reset. "
            "Right hand orange, left hand blue, target contacts as small spheres.</p>"
            f"<script>{_SCRIPT}</script>" + "".join(blocks) + "</body></html>")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page)
    return path
