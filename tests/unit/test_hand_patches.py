"""Hand-sized contact sets (bigrasp.hand_patches) and the balanced contacts built on them
(bigrasp.hand_contacts): the sets' geometry, the refinement measured on them, and the rule that
moves the left hand when BCPN's sides leave no balanced pair."""
import numpy as np
import pytest

from bigrasp.contacts import ContactConfig
from bigrasp.errors import InputError
from bigrasp.hand_contacts import OFF_SIDES_NOTE, hand_contacts
from bigrasp.hand_patches import LEFT, RIGHT, HandPatches, balanced_left_anchor, patch_contacts
from bigrasp.physics import balance_distance
from bigrasp.refinement import RefineConfig


def _plate(z=0.0, n=41, half=0.2):
    """A square grid of points (spacing 2 half / (n - 1)) in the plane z = ``z``."""
    u = np.linspace(-half, half, n)
    x, y = np.meshgrid(u, u, indexing="ij")
    return np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], axis=1)


def test_a_set_is_the_core_disc_plus_the_hands_labelled_points_within_reach():
    p = _plate()                                       # spacing 1 cm at scale 1 (metres = units)
    labels = np.zeros(len(p), int)
    labels[(p[:, 0] > 0.06) & (np.abs(p[:, 1]) < 0.011)] = RIGHT     # a labelled strip along +x
    labels[(p[:, 0] < -0.001) & (np.abs(p[:, 1]) < 0.011)] = LEFT    # the other hand's strip along -x
    patches = HandPatches(p, labels, 1.0, core_radius_m=0.03, reach_m=0.1)
    a = int(np.argmin(np.linalg.norm(p, axis=1)))     # the anchor at the origin
    got = set(patches.members(a, RIGHT).tolist())
    near = np.linalg.norm(p, axis=1)
    g_core = set(np.flatnonzero(near <= 0.03 + 1e-9).tolist())   # on a flat grid graph distance >= Euclidean
    assert got >= {i for i in g_core if near[i] <= 0.02}          # every point close to the anchor, any label
    strip = set(np.flatnonzero((labels == RIGHT) & (p[:, 0] <= 0.09)).tolist())
    assert strip <= got                                           # its own labelled points within reach
    far_strip = set(np.flatnonzero((labels == RIGHT) & (p[:, 0] >= 0.13)).tolist())
    assert not (far_strip & got)                                  # but not beyond it
    assert not any(labels[i] == LEFT and near[i] > 0.031 for i in got)   # the other hand's only in the core
    assert 0.03 <= patches.reach(a, RIGHT) <= 0.1
    assert patches.hand_sized(a, RIGHT)


def test_a_set_does_not_jump_to_a_surface_near_in_space_but_not_along_the_surface():
    top, bottom = _plate(0.008), _plate(-0.008)       # two plates 16 mm apart, points 10 mm apart in each
    top = top[np.abs(top[:, 0]) < 0.15]
    p = np.concatenate([top, bottom])
    patches = HandPatches(p, np.zeros(len(p), int), 1.0, core_radius_m=0.03, reach_m=0.03, graph_k=4)
    a = int(np.argmin(np.linalg.norm(top, axis=1)))   # on the top plate
    assert (p[patches.members(a, RIGHT), 2] > 0).all()


def test_a_patch_on_a_tiny_loose_piece_is_not_hand_sized():
    piece = np.array([[0.5, 0.5, 0.0], [0.505, 0.5, 0.0], [0.5, 0.505, 0.0]])
    p = np.concatenate([_plate(), piece])
    patches = HandPatches(p, np.zeros(len(p), int), 1.0, core_radius_m=0.02, reach_m=0.04, graph_k=2)
    assert not patches.hand_sized(len(p) - 1, LEFT)
    assert patches.reach(len(p) - 1, LEFT) < 0.01


def test_bad_patch_inputs_are_named():
    p = _plate()
    with pytest.raises(InputError, match="scale"):
        HandPatches(p, np.zeros(len(p), int), 0.0, core_radius_m=0.02, reach_m=0.04)
    with pytest.raises(InputError, match="core_radius_m"):
        HandPatches(p, np.zeros(len(p), int), 1.0, core_radius_m=0.05, reach_m=0.04)


def test_overlapping_sets_split_by_the_nearer_anchor():
    p = _plate()
    patches = HandPatches(p, np.zeros(len(p), int), 1.0, core_radius_m=0.05, reach_m=0.05)
    r = int(np.argmin(np.linalg.norm(p - [0.02, 0, 0], axis=1)))
    left = int(np.argmin(np.linalg.norm(p - [-0.02, 0, 0], axis=1)))
    c = patch_contacts(patches, r, left)
    assert not set(c.right_idx) & set(c.left_idx)
    assert (p[c.right_idx, 0] >= -1e-9).all() and (p[c.left_idx, 0] <= 1e-9).all()


def _rod(n=1200, seed=0, x0=-1.0):
    """Points on a rod along x from ``x0`` to 1 (radius 0.05; normalised frame, the balance line x = 0)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(x0, 1, n)
    t = rng.uniform(0, 2 * np.pi, n)
    return np.stack([x, 0.05 * np.cos(t), 0.05 * np.sin(t)], axis=1).astype(np.float32)


def test_when_the_sides_leave_no_balanced_pair_the_right_hand_stays_and_the_left_moves():
    """A screwdriver as BCPN labels it: right-handed handle -0.2 < x < 0.5, the shaft beyond
    unlabelled. Any left hand on the shaft puts the midpoint at least 0.15 off the balance line;
    the rule keeps the right hand on its label and moves the left hand to balance it."""
    p = _rod(x0=-0.2)
    sides = np.where(p[:, 0] < 0.5, RIGHT, 0)
    b = np.where(p[:, 0] < 0.5, 0.9 - 0.3 * np.abs(p[:, 0] + 0.2), 0.5).astype(np.float32)  # right peak at the end
    scale = 0.1                                         # 12 cm long
    cfg = ContactConfig(core_radius_m=0.01, reach_m=0.02)
    hands = hand_contacts(p, b, sides, scale, RefineConfig(max_iters=30, patience=10), cfg)
    c = hands.contacts
    assert OFF_SIDES_NOTE in hands.notes
    assert balance_distance(c.left_center, c.right_center) < 0.12
    assert sides[hands.anchors[0]] == RIGHT and p[hands.anchors[0], 0] < 0
    r, left = p[hands.anchors[0]], p[hands.anchors[1]]
    assert np.linalg.norm(left - r) >= 2 * 0.01 / scale - 1e-6   # two core radii apart: the hands share no surface
    assert left[0] < 0.5 and sides[hands.anchors[1]] == RIGHT   # on the handle, where balance needs it
    plain = hand_contacts(p, b, sides, scale, RefineConfig(max_iters=30, patience=10),
                          ContactConfig(core_radius_m=0.01, reach_m=0.02, balance_off_sides=False))
    assert OFF_SIDES_NOTE not in plain.notes
    assert sides[plain.anchors[1]] != RIGHT             # the paper's rule: the left hand off the right label
    assert balance_distance(plain.contacts.left_center, plain.contacts.right_center) >= 0.12   # and unbalanced
    assert not plain.refine.reached


def test_balanced_left_anchor_returns_none_when_nothing_balances():
    p = _rod()
    patches = HandPatches(p, np.full(len(p), RIGHT), 0.1, core_radius_m=0.01, reach_m=0.02)
    assert balanced_left_anchor(patches, np.ones(len(p)), np.array([0]), w_r=-1.0) is None


def _ycb():
    from pathlib import Path

    with np.load(Path(__file__).parents[1] / "data" / "ycb_clouds.npz") as z:
        names = sorted({k.split("/")[0] for k in z.files})
        return {n: (z[f"{n}/points"], float(z[f"{n}/scale"])) for n in names}


YCB = _ycb()


def _bump(p, centre, width=0.25):
    return np.exp(-np.sum((p - centre) ** 2, axis=1) / width ** 2)


def _generated(category: str, seed: int = 1):
    from bigrasp.objects.families import generate_object
    from bigrasp.objects.frame import frame_from_mesh
    from bigrasp.objects.sampling import sample_surface

    mesh = generate_object(category, seed).mesh
    sample = sample_surface(mesh, 2048, seed=0)
    frame = frame_from_mesh(mesh, sample.points)
    return frame.to_normalised(sample.points).astype(np.float32), float(frame.scale)


for _cat in ("mug", "pan", "kettle", "pot"):      # generated objects with thin handles
    YCB[f"generated_{_cat}"] = _generated(_cat)

HANDLE_RADIUS = {"025_mug": 0.7, "019_pitcher_base": 0.55}   # beyond the body's radius (0.65, 0.5)


@pytest.mark.parametrize("name", sorted(YCB))
def test_the_output_contacts_of_every_ycb_scan_and_handled_object_are_balanced_and_hand_sized(name):
    """A preference that puts the pair off balance: the right hand's best spot the point farthest
    from the vertical axis (the mug's and the pitcher's handle), the left hand's a quarter turn round
    from it, a weaker left spot across; the right-hand side the third of the object towards its
    spot. The default contacts end balanced as sets, hand-sized, the right hand on its side and on the handle."""
    p, scale = YCB[name]
    radial = np.linalg.norm(p[:, :2], axis=1)
    right_spot = p[radial.argmax()]
    d = right_spot[:2] / np.linalg.norm(right_spot[:2])
    beside, across = p[(p[:, :2] @ [-d[1], d[0]]).argmax()], p[(p[:, :2] @ -d).argmax()]
    b = np.clip(0.9 * _bump(p, right_spot) + 0.85 * _bump(p, beside) + 0.6 * _bump(p, across), 0, 1)
    sides = np.where(p[:, :2] @ d > 0.3, RIGHT, LEFT)   # BCPN's sides: the right hand's third of the object
    start = balance_distance(beside, right_spot)
    hands = hand_contacts(p, b.astype(np.float32), sides, scale, RefineConfig(), ContactConfig())
    c = hands.contacts
    assert balance_distance(c.left_center, c.right_center) < 0.12 < start
    assert all(hands.hand_sized().values())
    assert min(hands.reach_m().values()) >= 0.015
    assert sides[hands.anchors[0]] == RIGHT              # the right hand on its side (a tool's end cannot
    #                                                      balance: there it slides inwards along the handle)
    if name in HANDLE_RADIUS:                                        # on the handle
        assert radial[hands.anchors[0]] > HANDLE_RADIUS[name]


def test_ties_in_a_saturated_map_go_to_the_point_bcpn_is_surest_of():
    """B is 1 on two right-labelled regions (as BSPN's map is on a mug's handle and body); the
    tie-break puts the right hand on the region BCPN is more confident of, not the lowest index."""
    p = _rod(x0=-1.0)
    sides = np.where(np.abs(p[:, 0]) > 0.6, RIGHT, LEFT)
    sides[p[:, 0] < -0.6] = RIGHT
    b = np.where(np.abs(p[:, 0]) > 0.6, 1.0, 0.5).astype(np.float32)
    first = int(np.flatnonzero(sides == RIGHT)[0])          # where a plain argmax lands
    end = np.sign(p[first, 0])
    sure = np.where(np.sign(p[:, 0]) == end, 0.6, 0.9)      # BCPN surer of the other end
    cfg = ContactConfig(core_radius_m=0.01, reach_m=0.02)
    plain = hand_contacts(p, b, sides, 0.1, RefineConfig(max_iters=0), cfg)
    ranked = hand_contacts(p, b, sides, 0.1, RefineConfig(max_iters=0), cfg, tie_break=sure)
    assert plain.anchors[0] == first
    assert np.sign(p[ranked.anchors[0], 0]) == -end
    assert np.allclose(ranked.refine.b_refined, b, atol=1e-6)   # the map returned carries no tie-break
