"""GraspIt!'s autograsp (``bigrasp.grasp.autograsp.close_fingers``): fingers close until they touch."""
import numpy as np
import pytest
import torch
import trimesh

from bigrasp.grasp.autograsp import AutograspConfig, close_fingers, joint_chains
from bigrasp.grasp.hand_terms import collision_segments, hand_geometry, penetration_queries
from bigrasp.grasp.mesh_distance import MeshDistance
from bigrasp.hands.model import build_hand

GEO = hand_geometry(build_hand("right"), dtype=torch.float64)
CHAINS = sorted(set(joint_chains(GEO)))


def _gaps(pos, rot, q, md):
    """Per chain, the smallest gap (m) between its collision spheres and the mesh."""
    with torch.no_grad():
        frames = GEO.hand.fk(torch.tensor(pos[None]), torch.tensor(rot[None]), torch.tensor(q[None]))
        query, radii = penetration_queries(GEO, *collision_segments(GEO, frames))
    gap = md.signed(query[0].numpy()) - radii.numpy()
    sph = [c for c in GEO.hand.cap_chain for _ in range(GEO.samples)] + ["palm"] * len(GEO.hand.model.palm_spheres)
    return {c: gap[[s == c for s in sph]].min() for c in CHAINS + ["palm"]}


def _slab(z0: float):
    """A wide slab above the fingers (the palm faces +z, the fingers point along +x)."""
    box = trimesh.creation.box(extents=(0.2, 0.3, 0.04))
    box.apply_translation((0.14, 0.0, z0 + 0.02))
    return box, MeshDistance(box, spacing=0.004)


def test_every_finger_stops_at_the_surface_it_closes_onto():
    box, md = _slab(0.03)
    pos, rot, q = np.zeros(3), np.eye(3), np.zeros(len(GEO.hand.model.joints))
    cfg = AutograspConfig(clearance=0.0005)
    closed = close_fingers(GEO, pos[None], rot[None], q[None], md, cfg=cfg)[0]
    gaps = _gaps(pos, rot, closed, md)
    upper = GEO.hand.upper.numpy() - cfg.limit_margin
    flex = GEO.flexion.numpy().astype(bool)
    chains = np.array(joint_chains(GEO))
    touched = 0
    for c in CHAINS:
        j = (chains == c) & flex
        assert (closed[j] >= q[j] - 1e-9).all()                  # closing never opens a finger
        if np.allclose(closed[j], upper[j]):
            assert gaps[c] >= cfg.clearance - 1e-6                # closed fully without reaching the slab
        else:
            touched += 1                                          # stopped at the slab: clear, but within 2 mm
            assert cfg.clearance - 1e-6 <= gaps[c] <= cfg.clearance + 0.002, (c, gaps[c])
    assert touched >= 4                                           # the four fingers curl up into the slab
    assert not np.allclose(closed, q)


def test_fingers_with_nothing_in_reach_close_to_their_limits_and_abduction_stays():
    box, md = _slab(0.5)
    q = np.full(len(GEO.hand.model.joints), 0.1)
    cfg = AutograspConfig()
    closed = close_fingers(GEO, np.zeros((1, 3)), np.eye(3)[None], q[None], md, cfg=cfg)[0]
    flex = GEO.flexion.numpy().astype(bool)
    assert closed[flex] == pytest.approx(GEO.hand.upper.numpy()[flex] - cfg.limit_margin)
    assert closed[~flex] == pytest.approx(q[~flex])


def test_a_finger_already_touching_keeps_its_angles():
    box, md = _slab(0.0)            # the slab's underside at the palm: every finger starts inside it
    q = np.zeros(len(GEO.hand.model.joints))
    closed = close_fingers(GEO, np.zeros((1, 3)), np.eye(3)[None], q[None], md)[0]
    assert closed == pytest.approx(q)


def test_the_table_stops_a_finger_too():
    box, md = _slab(0.5)                   # the object far away: only the table is in reach
    rot = np.diag([1.0, -1.0, -1.0])       # palm facing down, fingers curling toward the table
    cfg = AutograspConfig(clearance=0.0005)
    closed = close_fingers(GEO, np.zeros((1, 3)), rot[None], np.zeros((1, 20)), md, ground_z=-0.03, cfg=cfg)[0]
    with torch.no_grad():
        frames = GEO.hand.fk(torch.zeros(1, 3, dtype=torch.float64), torch.tensor(rot[None]),
                             torch.tensor(closed[None]))
        query, radii = penetration_queries(GEO, *collision_segments(GEO, frames))
    above = (query[0, :, 2] + 0.03 - radii).numpy()
    assert above.min() >= cfg.clearance - 1e-6 and above.min() <= cfg.clearance + 0.002
    free = close_fingers(GEO, np.zeros((1, 3)), rot[None], np.zeros((1, 20)), md, cfg=cfg)[0]
    assert free.sum() > closed.sum() + 0.5       # without the table the fingers close further
