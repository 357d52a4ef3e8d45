"""The normalised frame: round trip, unit radius, and the solid's centre of mass."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from bigrasp.objects.frame import NormalisedFrame, frame_from_mesh, solid_center_of_mass
from bigrasp.objects.sampling import sample_surface


def _cylinder_with_off_axis_hole(R=1.0, r=0.4, d=0.5, h=1.0):
    cyl = trimesh.creation.cylinder(radius=R, height=h, sections=128)
    hole = trimesh.creation.cylinder(radius=r, height=1.5 * h, sections=128)
    hole.apply_translation([d, 0, 0])
    solid = cyl.difference(hole, engine="manifold")
    com_x = -(r**2 * d) / (R**2 - r**2)  # area-weighted: the removed disc sits at +d
    return solid, np.array([com_x, 0.0, 0.0])


def test_round_trip_and_unit_radius():
    box = trimesh.creation.box((0.1, 0.2, 0.3))
    box.apply_translation([1.0, -2.0, 0.5])
    points = sample_surface(box, 500, seed=0).points
    frame = frame_from_mesh(box, points)
    normalised = frame.to_normalised(points)
    assert np.allclose(frame.to_mesh(normalised), points)
    assert np.linalg.norm(normalised, axis=1).max() == pytest.approx(1.0)
    assert np.allclose(frame.to_normalised(frame.center), 0.0)
    assert frame.length_to_mesh(1.0) == pytest.approx(frame.scale)
    batch = np.stack([points, points + 0.01])  # (B, N, 3) broadcasts
    assert np.allclose(frame.to_mesh(frame.to_normalised(batch)), batch)


def test_off_centre_box_com_is_its_centre():
    box = trimesh.creation.box((0.1, 0.2, 0.3))
    box.apply_translation([0.3, 0.1, -0.2])
    center, method = solid_center_of_mass(box)
    assert method == "mesh_volume"
    assert np.allclose(center, [0.3, 0.1, -0.2])


def test_cylinder_with_hole_gives_analytic_com():
    solid, expected = _cylinder_with_off_axis_hole()
    assert solid.is_watertight
    center, method = solid_center_of_mass(solid)
    assert method == "mesh_volume"
    assert np.allclose(center, expected, atol=1e-3)  # 128-gon vs circle
    inverted = solid.copy()
    inverted.invert()
    assert np.allclose(solid_center_of_mass(inverted)[0], center)


def test_open_scan_uses_the_filled_voxel_solid():
    solid, expected = _cylinder_with_off_axis_hole()
    scan = solid.copy()
    scan.update_faces(np.arange(len(scan.faces)) != 5)  # a sliver-shaped hole in the wall
    assert not scan.is_watertight
    center, method = solid_center_of_mass(scan)
    assert method == "voxel_fill"
    assert np.allclose(center, expected, atol=0.01)  # pitch is 2 / 64 = 0.031


def test_widely_open_surface_is_a_thin_shell_or_its_convex_hull():
    box = trimesh.creation.box((1.0, 2.0, 3.0))
    box.apply_translation([0.5, 0.2, -1.0])
    box.update_faces(box.face_normals[:, 2] < 0.9)  # no lid: encloses nothing
    center, method = solid_center_of_mass(box)
    assert method == "surface_shell"
    # thin walls: bottom (area 2) at z = -1.5 relative, sides (area 18) centred at 0
    assert np.allclose(center, [0.5, 0.2, -1.0 - 2 * 1.5 / 20])
    center, method = solid_center_of_mass(box, open_fallback="convex_hull")
    assert method == "convex_hull"
    assert np.allclose(center, [0.5, 0.2, -1.0])


def test_frame_rejects_a_zero_scale():
    with pytest.raises(ValueError):
        NormalisedFrame(np.zeros(3), 0.0)
