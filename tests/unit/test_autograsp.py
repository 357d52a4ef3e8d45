"""GraspIt!'s autograsp (``bigrasp.grasp.autograsp.close_fingers``): fingers close until they touch."""
import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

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


def _close_fingers_every_sphere(geo, pos, rot, q, distance, ground_z, cfg):
    """The closing as a plain scan and bisection that tests every sphere of every chain at every
    point (no chain left out once it touches): the reference ``close_fingers`` must equal."""
    dt = geo.hand.lower.dtype
    pos, rot, q0 = (torch.as_tensor(a).to(dt) for a in (pos, rot, q))
    j_chain = joint_chains(geo)
    chains = sorted(set(j_chain))
    flex = geo.flexion.bool()
    target = torch.maximum(torch.where(flex, (geo.hand.upper - cfg.limit_margin).expand_as(q0), q0), q0)
    sph = [c for c in geo.hand.cap_chain for _ in range(geo.samples)] + ["palm"] * len(geo.hand.model.palm_spheres)
    masks = torch.tensor([[s == c for s in sph] for c in chains])
    jmask = torch.tensor([[jc == c for jc in j_chain] for c in chains], dtype=dt)

    def pose_at(s):
        return q0 + (s.to(dt) @ jmask) * (target - q0)

    def touching(qq):
        frames = geo.hand.fk(pos, rot, qq)
        query, radii = penetration_queries(geo, *collision_segments(geo, frames))
        B, Q = query.shape[:2]
        gap = torch.as_tensor(distance.signed(query.reshape(-1, 3).double().numpy()).reshape(B, Q)) - radii.double()[None]
        if ground_z is not None:
            gap = torch.minimum(gap, query[..., 2].double() - ground_z - radii.double()[None])
        return ((gap < cfg.clearance)[:, None, :] & masks[None]).any(-1)

    B, C = q0.shape[0], len(chains)
    grid = torch.linspace(0.0, 1.0, cfg.scan, dtype=torch.float64)
    first = torch.full((B, C), cfg.scan, dtype=torch.long)
    for k in range(cfg.scan):
        hit = touching(pose_at(grid[k].expand(B, C)))
        first = torch.where(hit & (first == cfg.scan), torch.full_like(first, k), first)
    lo = grid[(first - 1).clamp_min(0)].expand(B, C).clone()
    hi = grid[first.clamp_max(cfg.scan - 1)].expand(B, C).clone()
    for _ in range(cfg.bisect):
        mid = 0.5 * (lo + hi)
        hit = touching(pose_at(mid))
        lo, hi = torch.where(hit, lo, mid), torch.where(hit, mid, hi)
    return pose_at(lo).double().numpy()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_closing_equals_the_scan_that_tests_every_sphere(dtype):
    """``close_fingers`` queries only the chains still closing (and no palm sphere); the joints are
    the very same as a scan that tests every sphere at every point, on random poses around a
    torus (a handle's loop) with the table under it."""
    geo = GEO if dtype == torch.float64 else hand_geometry(build_hand("right"))
    torus = trimesh.creation.torus(0.06, 0.015)
    md = MeshDistance(torus, spacing=0.004)
    rng = np.random.default_rng(3)
    B = 48
    pos = rng.normal(0.0, 0.05, (B, 3)) + [-0.05, 0.0, 0.04]
    rot = Rotation.random(B, random_state=4).as_matrix()
    q = rng.uniform(0.0, 0.6, (B, len(GEO.hand.model.joints)))
    cfg = AutograspConfig()
    for ground in (None, -0.02):
        got = close_fingers(geo, pos, rot, q, md, ground, cfg)
        ref = _close_fingers_every_sphere(geo, pos, rot, q, md, ground, cfg)
        assert np.array_equal(got, ref)
        assert not np.array_equal(got, np.asarray(q, dtype=got.dtype))   # the poses did close


def _bar_over_the_fingers():
    """A 2 cm bar across the fingers, 8 mm above their proximal phalanges (the palm faces +z)."""
    bar = trimesh.creation.cylinder(radius=0.01, height=0.12, sections=48)
    bar.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    bar.apply_translation((0.112, 0.0, 0.0095 + 0.01 + 0.008))
    return MeshDistance(bar, spacing=0.003)


def _link_gaps(q, md):
    """Per capsule link, the smallest gap (m) between its collision spheres and the mesh."""
    with torch.no_grad():
        frames = GEO.hand.fk(torch.zeros(1, 3, dtype=torch.float64), torch.eye(3, dtype=torch.float64)[None],
                             torch.tensor(q[None]))
        query, radii = penetration_queries(GEO, *collision_segments(GEO, frames))
    gap = md.signed(query[0].numpy()) - radii.numpy()
    links = np.array([c.link for c in GEO.hand.model.capsules for _ in range(GEO.samples)])
    return {lk: gap[: len(links)][links == lk].min() for lk in dict.fromkeys(links)}


def test_curling_fingers_close_on_beyond_the_phalanx_that_touches_first():
    """Closed as chains, the fingers stop on their first or second phalanx with the fingertips a
    centimetre or more off the bar; with ``curl_on`` the joints up to that phalanx keep their angles
    and the rest curl on until the fingertips touch the bar too."""
    md = _bar_over_the_fingers()
    q = np.zeros(len(GEO.hand.model.joints))
    chain = close_fingers(GEO, np.zeros((1, 3)), np.eye(3)[None], q[None], md, cfg=AutograspConfig())[0]
    wrapped = close_fingers(GEO, np.zeros((1, 3)), np.eye(3)[None], q[None], md, cfg=AutograspConfig(curl_on=True))[0]
    before, after = _link_gaps(chain, md), _link_gaps(wrapped, md)
    names = [j.name for j in GEO.hand.model.joints]
    for finger in ("index", "middle", "ring"):
        assert before[f"right_{finger}_proximal"] < 0.001                 # the first phalanx stops the chain
        assert before[f"right_{finger}_distal"] > 0.005                    # the fingertip stands off the bar
        assert 0.0005 - 1e-6 <= after[f"right_{finger}_distal"] <= 0.002  # ... and wraps onto it
        mcp = names.index(f"right_{finger}_mcp")
        assert wrapped[mcp] == pytest.approx(chain[mcp])                   # the touching phalanx stays put
        for joint in ("pip", "dip"):
            j = names.index(f"right_{finger}_{joint}")
            assert wrapped[j] > chain[j] + 0.3                            # the joints beyond it curl on
    assert min(after.values()) >= 0.0005 - 1e-6                            # and nothing enters the bar
    assert (wrapped >= chain - 1e-9).all()


def test_curling_fingers_enter_no_slab_and_change_nothing_with_nothing_in_reach():
    for z0 in (0.03, 0.5):      # the slab over the fingers, then out of reach
        box, md = _slab(z0)
        q = np.zeros((1, len(GEO.hand.model.joints)))
        chain = close_fingers(GEO, np.zeros((1, 3)), np.eye(3)[None], q, md, cfg=AutograspConfig())
        wrapped = close_fingers(GEO, np.zeros((1, 3)), np.eye(3)[None], q, md, cfg=AutograspConfig(curl_on=True))
        gaps = _link_gaps(wrapped[0], md)
        assert min(gaps.values()) >= 0.0005 - 1e-6
        if z0 > 0.1:
            assert np.array_equal(wrapped, chain)
