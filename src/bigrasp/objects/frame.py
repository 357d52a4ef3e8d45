"""The normalised frame the networks work in.

x_norm = (x - c) / s, with c the centre of mass of the solid at uniform density (the paper's
p_center in L_p, Sec. 3.3: "assuming the mass of the object is uniform, we set the object's
geometric center p_center as the center of gravity") and s the largest distance of a sampled
point from c, so the farthest point sits at radius 1. The paper's thresholds sigma_p and w_r
are read in this frame.

Centre of mass of the solid (``solid_center_of_mass``), in order of preference:
1. "mesh_volume": the exact volume integral (trimesh ``center_mass``) when the mesh is
   watertight and encloses a non-zero volume (the sign of the volume cancels in the ratio).
2. "voxel_fill": for open meshes, rasterise the surface at pitch = largest extent / 64, seal
   gaps of up to ~2 voxels by a morphological closing, fill the enclosed interior and average
   the voxel centres. It handles scans whose holes are small next to the object; it is
   accurate to a fraction of a pitch.
3. If filling adds (almost) nothing, the surface encloses no volume we can find: it is a
   single-sheet surface (ShapeNet-style thin-walled mug, bowl, pan) or a scan with a large
   opening. The default reading, "surface_shell", takes it as a thin wall of uniform thickness
   and uses the exact area-weighted centroid of the faces; ``open_fallback="convex_hull"``
   instead uses the convex hull's centre of mass (exact for a convex solid whose scan lacks
   a face, wrong for thin-walled vessels). A large missing face thus biases the default
   towards the scanned side: repair (hole filling) cannot close such openings.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy import ndimage

from bigrasp.objects.sampling import sample_uniform_surface

VOXEL_RESOLUTION = 64
FILL_GAIN_MIN = 1.2  # filled voxels / shell voxels above which the fill found an interior


@dataclass
class NormalisedFrame:
    """Similarity transform between the mesh frame (metres) and the normalised frame."""

    center: np.ndarray  # (3,) centre of mass in the mesh frame
    scale: float  # metres per normalised unit
    com_method: str = "given"

    def __post_init__(self) -> None:
        self.center = np.asarray(self.center, dtype=np.float64).reshape(3)
        self.scale = float(self.scale)
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"frame scale must be positive and finite, got {self.scale}")

    def to_normalised(self, x: np.ndarray) -> np.ndarray:
        """Mesh-frame points (..., 3) -> normalised points (..., 3). Directions are unchanged."""
        return (np.asarray(x, dtype=np.float64) - self.center) / self.scale

    def to_mesh(self, x: np.ndarray) -> np.ndarray:
        """Normalised points (..., 3) -> mesh-frame points (..., 3)."""
        return np.asarray(x, dtype=np.float64) * self.scale + self.center

    def length_to_mesh(self, d: float | np.ndarray) -> float | np.ndarray:
        """A distance in the normalised frame (e.g. a balance distance) in metres."""
        return d * self.scale


def solid_center_of_mass(mesh: trimesh.Trimesh, resolution: int = VOXEL_RESOLUTION,
                         open_fallback: str = "surface_shell") -> tuple[np.ndarray, str]:
    """Centre of mass (3,) of the solid bounded by ``mesh`` at uniform density, and the method."""
    extent = float(mesh.extents.max())
    if mesh.is_watertight:
        props = trimesh.triangles.mass_properties(mesh.triangles, skip_inertia=True)
        if abs(props.volume) > 1e-9 * extent**3 and np.isfinite(props.center_mass).all():
            return np.asarray(props.center_mass, dtype=np.float64), "mesh_volume"
    filled = _voxel_fill_center(mesh, extent / resolution)
    if filled is not None:
        return filled, "voxel_fill"
    if open_fallback == "convex_hull":
        return _convex_hull_center(mesh), "convex_hull"
    if open_fallback != "surface_shell":
        raise ValueError(f"open_fallback must be 'surface_shell' or 'convex_hull', got {open_fallback!r}")
    area = mesh.area_faces  # (F,)
    return (area[:, None] * mesh.triangles_center).sum(axis=0) / area.sum(), "surface_shell"


def _voxel_fill_center(mesh: trimesh.Trimesh, pitch: float, seed: int = 0) -> np.ndarray | None:
    """Mean of the solid voxel centres, or None when the voxel shell encloses nothing.

    The shell is rasterised from dense area-uniform surface samples (much faster than trimesh's
    subdividing voxeliser), closed by one dilation so gaps up to ~2 voxels seal, filled, and
    eroded back. Shell voxels count half: on average half of each lies inside the solid.
    """
    rng = np.random.default_rng(seed)
    n = int(min(4e6, max(1e4, 8.0 * mesh.area / pitch**2)))
    points, _ = sample_uniform_surface(mesh, n, rng)  # (n, 3)
    origin = points.min(axis=0) - 2.5 * pitch  # extreme planes fall on voxel centres
    idx = np.floor((points - origin) / pitch).astype(np.int64)  # (n, 3)
    shell = np.zeros(tuple(idx.max(axis=0) + 4), dtype=bool)
    shell[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    closed = ndimage.binary_dilation(shell, iterations=1)
    solid = ndimage.binary_erosion(ndimage.binary_fill_holes(closed), iterations=1) | shell
    if solid.sum() < FILL_GAIN_MIN * shell.sum():
        return None
    weight = solid.astype(np.float64) - 0.5 * shell  # (X, Y, Z)
    centre_idx = np.array(ndimage.center_of_mass(weight))
    return origin + (centre_idx + 0.5) * pitch


def _convex_hull_center(mesh: trimesh.Trimesh) -> np.ndarray:
    hull = mesh.convex_hull
    if hull.volume > 0:
        return np.asarray(hull.center_mass, dtype=np.float64)
    return np.asarray(mesh.vertices, dtype=np.float64).mean(axis=0)  # flat: no volume at all


def frame_from_mesh(mesh: trimesh.Trimesh, points: np.ndarray,
                    open_fallback: str = "surface_shell") -> NormalisedFrame:
    """Frame centred on the solid's centre of mass with the farthest of ``points`` at radius 1."""
    center, method = solid_center_of_mass(mesh, open_fallback=open_fallback)
    points = np.asarray(points, dtype=np.float64)  # (N, 3)
    scale = float(np.linalg.norm(points - center, axis=1).max())
    return NormalisedFrame(center, scale, method)
