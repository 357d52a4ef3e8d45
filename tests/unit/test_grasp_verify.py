"""The simulated candidate check (grasp.study.verify): pairings ranked by Q1 then energy, and the
first one that passes the perturbed lift chosen over a better-ranked one that drops."""
import json
from dataclasses import replace

import numpy as np
import pytest

from bigrasp.configs import from_mapping
from bigrasp.errors import InputError
from bigrasp.grasp.problem import GraspOptConfig
from bigrasp.grasp.study import (GraspStudyConfig, VerifyConfig, base_method, choice_tiers, grasp_trial, is_checked,
                                 ranked_pairings, seat_chosen, select_grasps, table1, targets_for, verified_selection)
from bigrasp.sim.placement import SeatConfig
from bigrasp.hands.model import build_hand
from bigrasp.hands.urdf import write_urdf
from bigrasp.sim.lift import LiftConfig
from bigrasp.sim.object_body import ObjectBodyConfig
from tests.unit.test_grasp_study import box_record
from tests.unit.test_sim_hand import HALF_X, palm_on_face


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("verify")
    rec = box_record(d)                                   # the 0.12 x 0.24 x 0.12 m box of test_sim_hand
    urdfs = {s: write_urdf(build_hand(s), d / f"{s}.urdf") for s in ("right", "left")}
    masks = None                                          # the lift test's default grip
    return d, rec, urdfs, masks


def same(chosen, pairing, tol=0.01) -> bool:
    """``chosen`` is ``pairing`` as the check returns it: seated on the collision shape (moved by
    millimetres at most)."""
    return [g.side for g in chosen] == [g.side for g in pairing] and all(
        np.linalg.norm(np.asarray(a.position) - np.asarray(b.position)) < tol for a, b in zip(chosen, pairing))


def unseated(mesh_path, grasps, *args, **kwargs):
    """``seat_grasps`` as the identity, for checks whose lift test is a stand-in."""
    return list(grasps), {}


def _with(g, energy, contacts):
    return replace(g, energy=energy, contact_points=np.asarray(contacts, float).reshape(-1, 3))


def test_pairings_rank_by_q1_then_energy(scene):
    _, rec, _, _ = scene
    right_face, left_face = [[HALF_X, 0.0, 0.0], [HALF_X, 0.03, 0.02]], [[-HALF_X, 0.0, 0.0], [-HALF_X, -0.03, 0.02]]
    lefts = [_with(palm_on_face("left", -1.0), 1.0, np.zeros((0, 3))),     # touches nothing: Q1 0
             _with(palm_on_face("left", -1.0), 3.0, left_face)]            # opposes the right hand
    rights = [_with(palm_on_face("right", 1.0), 2.0, right_face),
              _with(palm_on_face("right", 1.0), 0.5, np.zeros((0, 3)))]
    cfg = GraspStudyConfig(select_by="q1")
    ranked = ranked_pairings([lefts, rights], rec, cfg)
    assert len(ranked) == 4
    assert ranked[0][0] is lefts[1] and ranked[0][1] is rights[0]          # the only force closure first
    energies = [sum(g.energy for g in combo) for combo in ranked[1:]]      # the rest (Q1 0) by energy
    assert energies == sorted(energies) and energies[0] == pytest.approx(1.5)
    assert select_grasps([lefts, rights], rec, cfg) == ranked[0]


def test_pairings_rank_by_required_grip_then_energy(scene):
    """The default ranking: the pairing whose contacts can hold the weight first, the finite grip
    before the infinite ones, which follow by energy; a pose too deep in the object counts as inf."""
    _, rec, _, _ = scene
    right_face, left_face = [[HALF_X, 0.0, 0.0], [HALF_X, 0.03, 0.02]], [[-HALF_X, 0.0, 0.0], [-HALF_X, -0.03, 0.02]]
    lefts = [_with(palm_on_face("left", -1.0), 1.0, np.zeros((0, 3))),
             _with(palm_on_face("left", -1.0), 3.0, left_face)]
    rights = [_with(palm_on_face("right", 1.0), 2.0, right_face),
              _with(palm_on_face("right", 1.0), 0.5, np.zeros((0, 3)))]
    cfg = GraspStudyConfig()
    ranked = ranked_pairings([lefts, rights], rec, cfg)
    assert ranked[0][0] is lefts[1] and ranked[0][1] is rights[0]          # the two faces squeeze: finite grip
    energies = [sum(g.energy for g in combo) for combo in ranked[1:]]
    assert energies == sorted(energies)
    deep = [replace(g, penetration=0.01) for g in ranked[0]]
    assert ranked_pairings([[deep[0], lefts[0]], [deep[1]]], rec, cfg)[0][0] is lefts[0]  # both inf: by energy


def test_among_pairings_that_cannot_hold_one_clear_of_the_object_comes_first(scene):
    """All grips infinite (no contacts that carry the weight): a pairing with a hand deep in the
    object, or with the hands in each other, is ranked after every clear one, whatever its energy."""
    _, rec, _, _ = scene
    none = np.zeros((0, 3))
    deep = replace(_with(palm_on_face("left", -1.0), 0.1, none), penetration=0.01)
    clear = _with(palm_on_face("left", -1.0), 5.0, none)
    right = _with(palm_on_face("right", 1.0), 1.0, none)
    into_left = _with(palm_on_face("right", -1.0), 0.2, none)       # where the left hand is
    cfg = GraspStudyConfig()
    assert ranked_pairings([[deep, clear], [right]], rec, cfg)[0][0] is clear
    assert select_grasps([[deep, clear], [right]], rec, cfg)[0] is clear
    ranked = ranked_pairings([[clear], [into_left, right]], rec, cfg)
    assert ranked[0][1] is right and ranked[1][1] is into_left
    assert select_grasps([[clear], [into_left, right]], rec, cfg)[1] is right


def _seated_as(g, energy, points, normals, links):
    return replace(g, energy=energy, contact_points=np.asarray(points, float), contact_normals=np.asarray(normals, float),
                   contact_links=list(links))


def _squeeze_pinch_weak():
    """Three right hands seated on the box's x faces: a palm-and-index squeeze (least grip, thumb
    not opposed), a thumb-index pinch (thumb opposed) and a thumb and index on one face only."""
    h = HALF_X
    ys = [-0.03, -0.01, 0.01, 0.03]
    squeeze = _seated_as(palm_on_face("right", 1.0), 1.0,
                         [[h, y, 0.0] for y in ys] + [[-h, y, 0.0] for y in ys],
                         [[-1.0, 0.0, 0.0]] * 4 + [[1.0, 0.0, 0.0]] * 4, ["palm"] * 4 + ["right_index_distal"] * 4)
    pinch = _seated_as(palm_on_face("right", 1.0), 2.0, [[h, 0.0, 0.0], [-h, 0.0, 0.0]],
                       [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], ["right_thumb_distal", "right_index_distal"])
    weak = _seated_as(palm_on_face("right", 1.0), 2.0, [[h, 0.0, 0.0], [h, 0.01, 0.0]],     # one face only
                      [[-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], ["right_thumb_distal", "right_index_distal"])
    return squeeze, pinch, weak


def test_with_prefer_opposed_the_least_grip_among_thumb_opposed_hands_is_chosen(scene):
    """A palm-and-finger squeeze needs less grip than a thumb-index pinch; the choice takes the
    squeeze, and with ``prefer_opposed`` the pinch (the thumb opposes a finger). Where no opposed
    hand can hold the weight, the least grip of all is taken still."""
    _, rec, _, _ = scene
    h = HALF_X
    squeeze, pinch, weak = _squeeze_pinch_weak()
    cfg = GraspStudyConfig(opposed_single=False, force_closure_single=False)
    assert select_grasps([[squeeze, pinch]], rec, cfg)[0] is squeeze
    assert select_grasps([[squeeze, pinch]], rec, replace(cfg, prefer_opposed=True))[0] is pinch
    assert select_grasps([[squeeze, weak]], rec, replace(cfg, prefer_opposed=True))[0] is squeeze
    # opposition required of a single hand whatever the grip, not of two hands (force closure,
    # which comes before it by default, is the next test's)
    one = GraspStudyConfig(force_closure_single=False)
    assert select_grasps([[squeeze, pinch]], rec, one)[0] is pinch
    assert select_grasps([[squeeze, weak]], rec, one)[0] is squeeze       # none opposed: all of them
    left = _seated_as(palm_on_face("left", -1.0), 1.0, [[-h, 0.0, 0.0]], [[1.0, 0.0, 0.0]], ["palm"])
    assert select_grasps([[left], [squeeze, pinch]], rec, cfg)[1] is squeeze
    assert select_grasps([[left], [squeeze, pinch]], rec, one)[1] is squeeze
    # every later choice goes through the same tiers: the pairs seated in the first's place and the
    # checked methods' trials take a single hand's opposed candidates first, then the rest by grip
    assert [c[0] for c in ranked_pairings([[weak, squeeze, pinch]], rec, one)] == [pinch, squeeze, weak]
    assert [c[0] for c in ranked_pairings([[weak, squeeze, pinch]], rec, cfg)][0] is squeeze
    assert [c[1] for c in ranked_pairings([[left], [weak, squeeze, pinch]], rec, one)][0] is squeeze
    assert choice_tiers([[weak, squeeze, pinch]], one) == [[[pinch]], [[weak, squeeze]]]
    assert choice_tiers([[weak, squeeze]], one) == [[[weak, squeeze]]]       # none opposed: one tier


def test_a_single_hand_with_no_opposed_candidate_gets_fresh_seeds(scene, monkeypatch):
    """With ``opposed_retries``, a single hand none of whose seated candidates has its thumb
    opposed gets the candidates of the optimiser's next seeds too, until one has; the choice then
    takes the opposed one. With none asked for, an opposed candidate already there, two hands or
    unseated candidates, nothing more runs."""
    from bigrasp.grasp import study

    _, rec, _, _ = scene
    squeeze, pinch, _ = _squeeze_pinch_weak()
    by_seed = {0: [squeeze], 1: [squeeze], 2: [pinch]}
    seeds = []

    def optimise(side, targets, obj, opt, com=None):
        seeds.append(opt.seed)
        return by_seed[opt.seed], None

    monkeypatch.setattr(study, "optimise_hand_candidates", optimise)
    assert GraspStudyConfig().opposed_retries == 2                     # the default
    # the squeeze is in force closure, not opposed: these retries are the opposition's
    cfg = GraspStudyConfig(pinch_family=False, opposed_retries=0, force_closure_single=False)
    right = np.asarray(rec.points, float)[:8]
    grasps, _, _, per_hand = study.synthesise(rec, None, right, cfg, seat=lambda ph: ph)
    assert seeds == [0] and grasps[0] is squeeze                       # none asked for
    seeds.clear()
    grasps, _, _, per_hand = study.synthesise(rec, None, right, replace(cfg, opposed_retries=3), seat=lambda ph: ph)
    assert seeds == [0, 1, 2] and grasps[0] is pinch and per_hand[0] == [squeeze, squeeze, pinch]
    seeds.clear()
    by_seed[0] = [pinch]
    study.synthesise(rec, None, right, replace(cfg, opposed_retries=3), seat=lambda ph: ph)
    assert seeds == [0]                                                # opposed already: no retry
    seeds.clear()
    by_seed[0] = [squeeze]
    study.synthesise(rec, None, right, replace(cfg, opposed_retries=3), seat=None)
    assert seeds == [0]                                                # unseated: contacts unknown
    seeds.clear()
    monkeypatch.setattr(study, "optimise_hands_candidates", lambda left, right, obj, opt, com=None: (
        [([squeeze], None), ([squeeze], None)]))
    study.synthesise(rec, right, right, replace(cfg, opposed_retries=3), seat=lambda ph: ph)
    assert seeds == []                                                 # two hands: no retry (stacked batch)


def test_a_choice_that_needs_more_grip_than_its_targets_gets_fresh_seeds(scene, monkeypatch):
    """With ``grip_retries``, where the chosen grasp needs more than ``retry_grip_above`` weights a
    contact though the targets alone need at most that, every hand gets the candidates of the
    optimiser's next seeds, one batch at a time, until the choice needs at most that; the seeds
    follow those the thumb's opposition took. Targets that cannot carry the weight get none."""
    from bigrasp.grasp import study
    from bigrasp.grasp.holdability import target_grip

    _, rec, _, _ = scene
    h = HALF_X
    squeeze, pinch, weak = _squeeze_pinch_weak()
    left = _seated_as(palm_on_face("left", -1.0), 1.0, [[-h, 0.0, 0.0]], [[1.0, 0.0, 0.0]], ["palm"])
    pts, labels = np.asarray(rec.points, float), np.asarray(rec.labels)
    tl, tr = pts[labels == 2], pts[labels == 1]                  # the -x and the +x face's patches
    assert target_grip([tl, tr], rec.points, rec.normals, rec.center) < 0.05      # two faces: holdable
    assert target_grip([None, tr], rec.points, rec.normals, rec.center) == float("inf")   # one face cannot
    assert GraspStudyConfig().grip_retries == 2                        # the default
    cfg = GraspStudyConfig(pinch_family=False, opposed_retries=0, grip_retries=0, force_closure_single=False)
    assert cfg.retry_grip_above == 1.0
    assert study.pairing_grip([left, weak], rec, cfg) > 1.0 >= study.pairing_grip([left, squeeze], rec, cfg)
    by_seed = {0: [weak], 1: [squeeze], 2: [pinch]}
    seeds = []

    def optimise_two(tl_, tr_, obj, opt, com=None):
        seeds.append(opt.seed)
        return [([left], None), (by_seed[opt.seed], None)]

    monkeypatch.setattr(study, "optimise_hands_candidates", optimise_two)
    grasps, _, _, per_hand = study.synthesise(rec, tl, tr, cfg, seat=lambda ph: ph)
    assert seeds == [0] and grasps[1] is weak                          # none asked for
    seeds.clear()
    grasps, _, _, per_hand = study.synthesise(rec, tl, tr, replace(cfg, grip_retries=2), seat=lambda ph: ph)
    assert seeds == [0, 1] and grasps[1] is squeeze                    # the second batch holds: no third
    assert per_hand == [[left, left], [weak, squeeze]]
    seeds.clear()
    study.synthesise(rec, tl, tr, replace(cfg, grip_retries=2, retry_grip_above=1.5), seat=lambda ph: ph)
    assert seeds == [0]                                                # 1.22 weights within the bound
    seeds.clear()
    study.synthesise(rec, tl, tr, replace(cfg, grip_retries=2), seat=None)
    assert seeds == [0]                                                # unseated: contacts unknown

    def optimise_one(side, targets, obj, opt, com=None):
        seeds.append(opt.seed)
        return by_seed[opt.seed], None

    monkeypatch.setattr(study, "optimise_hand_candidates", optimise_one)
    seeds.clear()
    study.synthesise(rec, None, tr, replace(cfg, grip_retries=2), seat=lambda ph: ph)
    assert seeds == [0]                                                # one face's targets: no retry
    seeds.clear()
    both = np.concatenate([tl, tr])
    by_seed.update({0: [weak], 1: [pinch], 2: [squeeze], 3: [pinch]})
    grasps, _, _, per_hand = study.synthesise(rec, None, both, replace(cfg, opposed_retries=1, grip_retries=2),
                                              seat=lambda ph: ph)
    # seed 1 for the thumb's opposition, then 2 and 3 for the grip: the opposed pinch (1.22
    # weights) stays first among a single hand's candidates, so both grip batches run
    assert seeds == [0, 1, 2, 3] and grasps[0] is pinch and per_hand[0] == [weak, pinch, squeeze, pinch]
    rows = study._candidate_fields([[replace(g, seed=k) for g, k in zip(per_hand[0], [0, 1, 2, 3])]])
    assert rows["candidates"] == 4 and rows["batches"] == 4             # the first batch and three fresh ones
    assert study._candidate_fields([[replace(left, seed=0)], [replace(weak, seed=0)]])["batches"] == 1


def test_a_fresh_batch_pinches_a_flat_part_where_no_pinch_stands_a_pad_high(scene, monkeypatch):
    """``opposed_flat_pinch``: a single hand with no opposed candidate whose targets have no pinch
    a pad's radius above the support (a part lying flat) gets, in its fresh batches only, a pinch
    family sought at the lower height; the choice then takes that opposed pinch. Off (0), the
    fresh batch has no pinch family, as before."""
    from bigrasp.grasp import study

    _, rec, _, _ = scene
    squeeze, pinch, _ = _squeeze_pinch_weak()
    heights = []

    def setup(sides, rec_, com, cfg):
        heights.append(cfg.verify.pinch_faces.min_height)
        return [None] if cfg.verify.pinch_faces.min_height > 0.005 else [(np.zeros((2, 3)), cfg.opt)]

    monkeypatch.setattr(study, "_pinch_setup", setup)
    monkeypatch.setattr(study, "optimise_hand_candidates", lambda *a, **k: ([squeeze], None))
    monkeypatch.setattr(study, "optimise_hand_families", lambda side, fams, obj, com=None: [([squeeze], None),
                                                                                           ([pinch], None)])
    right = np.asarray(rec.points, float)[:8]
    cfg = GraspStudyConfig(opposed_retries=1, force_closure_single=False)
    assert cfg.opposed_flat_pinch == 0.003 and cfg.verify.pinch_faces.min_height == 0.009
    grasps, _, _, per_hand = study.synthesise(rec, None, right, cfg, seat=lambda ph: ph)
    assert heights == [0.009, 0.009, 0.003]                            # main batch, fresh batch, its flat pinch
    assert [g.family for g in per_hand[0]] == ["wrap", "wrap", "pinch"] and grasps[0].family == "pinch"
    heights.clear()
    grasps, _, _, per_hand = study.synthesise(rec, None, right, replace(cfg, opposed_flat_pinch=0.0),
                                              seat=lambda ph: ph)
    assert heights == [0.009, 0.009] and per_hand[0] == [squeeze, squeeze]
    with pytest.raises(ValueError, match="opposed_flat_pinch"):
        replace(cfg, opposed_flat_pinch=-0.001).validate()


def test_a_pair_that_seats_into_itself_gives_way_to_the_next_pairing(scene):
    """The chosen pairing puts the right hand where the left one is; seated as a pair (with a back-off
    too short to clear it) it would start infeasible, so the next pairing in the choice's order, the
    right hand on the other face, is seated and taken."""
    d, rec, urdfs, _ = scene
    left = palm_on_face("left", -1.0)
    into_left, right = palm_on_face("right", -1.0), palm_on_face("right", 1.0)
    cfg = replace(_cfg(d), seat=SeatConfig(max_back=0.004))
    grasps, info, rank = seat_chosen(rec, [left, into_left], [[left], [into_left, right]], urdfs, cfg, 0.5)
    assert rank == 1 and max(v["depth_mm"] for v in info.values()) <= 2.0
    assert same(grasps, [left, right])
    grasps, info, rank = seat_chosen(rec, [left, into_left], [[left], [into_left, right]], urdfs,
                                     replace(cfg, pair_seat_tries=1), 0.5)
    assert rank == 0 and max(v["depth_mm"] for v in info.values()) > 2.0      # tried no other
    grasps, info, rank = seat_chosen(rec, [left, right], [[left], [into_left, right]], urdfs, cfg, 0.5)
    assert rank == 0 and same(grasps, [left, right])                          # clear: the choice stays


def _cfg(d, **verify) -> GraspStudyConfig:
    lift = LiftConfig(object=ObjectBodyConfig(cache_dir=str(d / "cache")))
    return GraspStudyConfig(lift=lift, verify=VerifyConfig(**verify))


@pytest.mark.slow
def test_the_first_pairing_that_passes_the_perturbed_lift_is_chosen(scene):
    d, rec, urdfs, masks = scene
    far = [palm_on_face("left", -1.0, gap=0.12), palm_on_face("right", 1.0, gap=0.12)]   # out of reach
    clamp = [palm_on_face("left", -1.0), palm_on_face("right", 1.0)]                    # lifts the box
    cfg = _cfg(d, lifts=1, jitter_m=0.001, mass_factor=1.25)
    chosen, info = verified_selection(rec.mesh_path, [far, clamp], urdfs, cfg, 0.5, masks)
    assert same(chosen, clamp)
    assert info == {"verify_tried": 2, "verify_passed": True, "verify_rank": 1}


@pytest.mark.slow
def test_when_no_pairing_passes_the_best_ranked_is_kept_and_flagged(scene):
    d, rec, urdfs, masks = scene
    far = [palm_on_face("left", -1.0, gap=0.12), palm_on_face("right", 1.0, gap=0.12)]
    farther = [palm_on_face("left", -1.0, gap=0.2), palm_on_face("right", 1.0, gap=0.2)]
    chosen, info = verified_selection(rec.mesh_path, [far, farther], urdfs, _cfg(d, lifts=2), 0.5, masks)
    assert same(chosen, far)
    assert info == {"verify_tried": 2, "verify_passed": False, "verify_rank": 0}


@pytest.mark.parametrize("bad", [{"lifts": 0}, {"max_pairings": 0}, {"jitter_m": -0.001}, {"mass_factor": 0.0},
                                 {"max_tilt_deg": 0.0}, {"init_top_fraction": 1.5}, {"top_k_from_above": -1},
                                 {"fallback": "best"}, {"compare": 0}, {"retries": -1}, {"pinch_faces": {"max_width": 0.001}},
                                 {"jitter_m": float("nan")}, {"compare": 5, "max_pairings": 4}])
def test_bad_verify_settings_are_config_errors(bad):
    with pytest.raises(InputError, match="verify"):
        from_mapping(GraspStudyConfig, {"verify": bad}, "grasp.study")


@pytest.mark.parametrize("bad, key", [({"mode": "Joint"}, "mode"), ({"contact_points_per_hand": 0}, "contact_points_per_hand"),
                                      ({"surface_points": 0}, "surface_points"), ({"ground_points": -1}, "ground_points"),
                                      ({"lift": {"lift_speed": 0.0}}, "lift.lift_speed"),
                                      ({"lift": {"hold_time": -0.1}}, "lift.hold_time"),
                                      ({"lift": {"arm_force": 0.0}}, "lift.arm_force"),
                                      ({"lift": {"object": {"decomposition": "hull"}}}, "decomposition"),
                                      ({"seat": {"step": 0.0}}, "seat.step"),
                                      ({"lift": {"solver_iterations": 0}}, "lift.solver_iterations"),
                                      ({"lift": {"time_step": float("nan")}}, "lift.time_step")])
def test_bad_study_and_lift_settings_are_config_errors_naming_the_key(bad, key):
    with pytest.raises(InputError, match=key.replace(".", r"\.")):
        from_mapping(GraspStudyConfig, bad, "grasp.study")


def test_the_default_study_and_lift_settings_are_valid():
    GraspStudyConfig().validate()
    LiftConfig().validate()


def test_checked_methods_use_their_base_methods_targets(scene):
    _, rec, _, _ = scene
    assert base_method("ours_checked") == "ours" and is_checked("single_checked") and not is_checked("ours")
    assert not is_checked("mine_checked")
    for a, b in zip(targets_for("annotation_checked", rec), targets_for("annotation", rec)):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(InputError, match="mine_checked"):
        targets_for("mine_checked", rec)
    rows = [{"method": m, "category": "pot", "success": s}
            for m, s in (("ours", False), ("ours_checked", True), ("single", False))]
    assert list(table1(rows).index) == ["single-handed", "ours", "ours + sim check"]


@pytest.mark.slow
def test_a_checked_trial_records_the_check_and_an_unchecked_one_does_not(scene, tmp_path):
    d, rec, _, _ = scene
    cfg = GraspStudyConfig(opt=GraspOptConfig(n_init=16, steps=80, top_k=2), contact_points_per_hand=16,
                           hand_cache_dir=str(tmp_path / "hands"), masses={"pot": 0.4},
                           verify=VerifyConfig(lifts=1, jitter_m=0.0, mass_factor=1.0))
    cfg.lift.object.cache_dir = str(tmp_path / "vhacd")
    left, right = targets_for("annotation", rec)
    plain = grasp_trial(rec, "annotation", left, right, cfg, work_dir=tmp_path / "plain", picture=False)
    checked = grasp_trial(rec, "annotation_checked", left, right, cfg, work_dir=tmp_path / "checked", picture=False)
    assert "verify_tried" not in plain and checked["method"] == "annotation_checked"
    assert checked["verify_tried"] >= 1 and checked["verify_s"] > 0
    # the check is an unperturbed lift here, so a passing pairing lifts again in the study's own test
    assert checked["success"] == checked["verify_passed"]


def test_checked_methods_seed_from_above_and_keep_the_best_of_both_families():
    import torch

    from bigrasp.grasp.optimise import candidate_order
    from bigrasp.grasp.study import checked_config

    cfg = GraspStudyConfig(verify=VerifyConfig(init_top_fraction=0.5, top_k_from_above=2))
    checked = checked_config(cfg)
    assert checked.opt.init_top_fraction == 0.5 and checked.opt.top_k_from_above == 2
    assert cfg.opt.init_top_fraction == 0.0 and cfg.opt.top_k_from_above == 0     # the unchecked config as it was
    energy = torch.tensor([5.0, 1.0, 2.0, 3.0, 9.0, 8.0, 0.5, 7.0])              # seeds 4-7 come from above
    assert candidate_order(energy, cfg.opt) == [6, 1, 2, 3]                        # the 4 lowest energies
    assert candidate_order(energy, checked.opt) == [6, 1, 2, 7]                    # 2 of each family, by energy


def test_a_checked_method_needs_the_lift_test_and_separate_synthesis(scene, tmp_path):
    _, rec, _, _ = scene
    left, right = targets_for("annotation", rec)
    for cfg, simulate in ((GraspStudyConfig(mode="joint"), True), (GraspStudyConfig(), False)):
        with pytest.raises(InputError, match="annotation_checked"):
            grasp_trial(rec, "annotation_checked", left, right, cfg, work_dir=tmp_path, simulate=simulate)
    with pytest.raises(InputError, match="top_k_from_above"):
        from_mapping(GraspStudyConfig, {"verify": {"top_k_from_above": 5}}, "grasp.study")


@pytest.mark.slow
def test_the_unchecked_fallback_takes_the_unchecked_methods_grasp_when_nothing_passes(scene, tmp_path):
    d, rec, _, _ = scene
    cfg = GraspStudyConfig(opt=GraspOptConfig(n_init=16, steps=80, top_k=2), contact_points_per_hand=16,
                           hand_cache_dir=str(tmp_path / "hands"), masses={"pot": 0.4},
                           verify=VerifyConfig(lifts=1, mass_factor=1000.0, fallback="unchecked",
                                               retries=1))  # 400 kg: none passes, nor a fresh round
    cfg.lift.object.cache_dir = str(tmp_path / "vhacd")
    left, right = targets_for("annotation", rec)
    plain = grasp_trial(rec, "annotation", left, right, cfg, work_dir=tmp_path / "plain", picture=False)
    checked = grasp_trial(rec, "annotation_checked", left, right, cfg, work_dir=tmp_path / "checked", picture=False)
    assert not checked["verify_passed"] and checked["verify_fallback"] == "unchecked"
    assert checked["verify_tried"] == 2 * 4                # the 2 x 2 pairings, then 2 x 2 fresh ones (no pinch on a box)
    assert plain["candidates"] == 2 * 2 and 0 <= plain["candidates_opposed"] <= 2 * 2   # top_k of each hand
    hands = [json.loads((tmp_path / t / "grasp.json").read_text())["hands"] for t in ("plain", "checked")]
    for side in ("left", "right"):
        np.testing.assert_allclose(hands[0][side]["position"], hands[1][side]["position"])
        np.testing.assert_allclose(hands[0][side]["joints"], hands[1][side]["joints"])
    assert checked["success"] == plain["success"]


class _FakeLift:
    """A stand-in for the lift test: a pairing passes when its right hand's energy is in ``tilts``,
    with that tilt (deg)."""

    def __init__(self, tilts: dict):
        self.tilts, self.calls = tilts, 0

    def __call__(self, mesh_path, grasps, *args, **kwargs):
        from types import SimpleNamespace
        self.calls += 1
        tilt = self.tilts.get(grasps[-1].energy)
        return SimpleNamespace(success=tilt is not None, tilt_deg=tilt or 90.0)


def test_compare_takes_the_steadiest_of_the_first_passing_pairings(scene, monkeypatch):
    import bigrasp.grasp.study as study
    _, rec, urdfs, masks = scene
    pairings = [[_with(palm_on_face("right", 1.0), e, np.zeros((0, 3)))] for e in (0.0, 1.0, 2.0, 3.0)]
    monkeypatch.setattr(study, "lift_test", _FakeLift({1.0: 12.0, 2.0: 4.0, 3.0: 1.0}))   # the first fails
    monkeypatch.setattr(study, "seat_grasps", unseated)
    cfg = GraspStudyConfig(verify=VerifyConfig(lifts=2, compare=1))
    chosen, info = verified_selection(rec.mesh_path, pairings, urdfs, cfg, 0.5, masks)
    assert same(chosen, pairings[1]) and info == {"verify_tried": 2, "verify_passed": True, "verify_rank": 1}
    chosen, info = verified_selection(rec.mesh_path, pairings, urdfs, replace(cfg, verify=VerifyConfig(lifts=2, compare=2)),
                                      0.5, masks)
    assert same(chosen, pairings[2]) and info == {"verify_tried": 3, "verify_passed": True, "verify_rank": 2}


def test_the_pinch_round_checks_the_pinch_poses_and_keeps_the_other_hands_candidates(scene, monkeypatch):
    import bigrasp.grasp.study as study
    _, rec, urdfs, masks = scene
    lg, rg = _with(palm_on_face("left", -1.0), 0.0, np.zeros((0, 3))), _with(palm_on_face("right", 1.0), 1.0, np.zeros((0, 3)))
    rp = _with(palm_on_face("right", 1.0), 7.0, np.zeros((0, 3)))                         # the right hand's pinch
    monkeypatch.setattr(study, "lift_test", _FakeLift({7.0: 3.0}))                       # only the pinch lifts
    monkeypatch.setattr(study, "seat_grasps", unseated)
    before = {"verify_tried": 16, "verify_passed": False, "verify_rank": 0}
    cfg = GraspStudyConfig(verify=VerifyConfig(lifts=1, pinch=True))
    monkeypatch.setattr(study, "pinch_hands", lambda *a, **k: [None, [rp]])               # the left hand has none
    grasps, info = study._pinch_round(rec, np.zeros((8, 3)), np.zeros((8, 3)), [[lg], [rg]], [lg, rg], before,
                                      urdfs, cfg, 0.5, masks)
    assert grasps == [lg, rp]
    assert info == {"verify_tried": 17, "verify_passed": True, "verify_rank": 16, "verify_pinch": True}
    monkeypatch.setattr(study, "pinch_hands", lambda *a, **k: [None, None])               # no pinch anywhere
    grasps, info = study._pinch_round(rec, np.zeros((8, 3)), np.zeros((8, 3)), [[lg], [rg]], [lg, rg], before,
                                      urdfs, cfg, 0.5, masks)
    assert grasps == [lg, rg] and info == {**before, "verify_pinch": False}


def test_the_retry_rounds_check_fresh_candidates_from_new_seeds_until_one_passes(scene, monkeypatch):
    import bigrasp.grasp.study as study
    _, rec, urdfs, masks = scene
    seeds = []

    def fake_optimise(rec, left, right, cfg):       # one candidate per hand; its energy names its seed
        seeds.append(cfg.opt.seed)
        per_hand = [[_with(palm_on_face(s, f), float(cfg.opt.seed), np.zeros((0, 3)))]
                    for s, f in (("left", -1.0), ("right", 1.0))]
        return [c[0] for c in per_hand], 0.0, {}, per_hand

    monkeypatch.setattr(study, "synthesise", fake_optimise)
    monkeypatch.setattr(study, "lift_test", _FakeLift({12.0: 3.0}))     # only the candidates of seed 12 lift
    monkeypatch.setattr(study, "seat_grasps", unseated)
    before = {"verify_tried": 16, "verify_passed": False, "verify_rank": 0}
    cfg = GraspStudyConfig(opt=GraspOptConfig(seed=10), verify=VerifyConfig(lifts=2, pinch=False))
    kept = ["unchecked"]
    grasps, info = study._retry_round(rec, np.zeros((8, 3)), np.zeros((8, 3)), kept, before, urdfs, cfg, 1, 0.5,
                                      masks)
    assert seeds == [11] and grasps is kept and info == {**before, "verify_tried": 17}
    grasps, info = study._retry_round(rec, np.zeros((8, 3)), np.zeros((8, 3)), kept, info, urdfs, cfg, 2, 0.5, masks)
    assert seeds == [11, 12] and [g.energy for g in grasps] == [12.0, 12.0]
    assert info == {"verify_tried": 18, "verify_passed": True, "verify_rank": 17, "verify_retry": 2}

    # with the pinch family on, a round whose fresh candidates fail checks the pinch from the same seeds
    pinch_seeds = []

    def fake_pinch(sides, points, normals, obj, opt, faces, com):
        pinch_seeds.append(opt.seed)
        return [None, [_with(palm_on_face("right", 1.0), 12.0, np.zeros((0, 3)))]]   # the right hand's pinch lifts

    monkeypatch.setattr(study, "pinch_hands", fake_pinch)
    cfg = replace(cfg, verify=VerifyConfig(lifts=2, pinch=True))
    grasps, info = study._retry_round(rec, np.zeros((8, 3)), np.zeros((8, 3)), kept, before, urdfs, cfg, 1, 0.5, masks)
    assert pinch_seeds == [11] and [g.energy for g in grasps] == [11.0, 12.0]
    assert info == {"verify_tried": 18, "verify_passed": True, "verify_rank": 17, "verify_pinch": True,
                    "verify_retry": 1}


def test_without_a_known_mass_the_check_weighs_the_object_at_the_uniform_density(scene, monkeypatch):
    """A user's mesh has no YCB or category mass: the check's heavier object is then the simulator's
    uniform-density mass times mass_factor (it used to fail on None * mass_factor)."""
    import bigrasp.grasp.study as study
    d, rec, urdfs, masks = scene
    seen = []

    def fake_lift(mesh_path, grasps, *args, mass=None, **kwargs):
        from types import SimpleNamespace
        seen.append(mass)
        return SimpleNamespace(success=True, tilt_deg=1.0)

    monkeypatch.setattr(study, "lift_test", fake_lift)
    monkeypatch.setattr(study, "seat_grasps", unseated)
    cfg = _cfg(d, lifts=2, compare=1, mass_factor=1.25)
    pairing = [palm_on_face("left", -1.0), palm_on_face("right", 1.0)]
    chosen, info = verified_selection(rec.mesh_path, [pairing], urdfs, cfg, None, masks)
    box_volume = 0.12 * 0.24 * 0.12
    assert same(chosen, pairing) and info["verify_passed"]
    assert seen == pytest.approx([cfg.lift.object.density * box_volume * 1.25] * 2, rel=1e-6)


def test_a_missing_mesh_is_a_clear_error_before_any_optimisation(scene, tmp_path, monkeypatch):
    import bigrasp.grasp.study as study
    _, rec, _, _ = scene
    monkeypatch.setattr(study, "synthesise", lambda *a, **k: pytest.fail("optimised before the mesh was checked"))
    gone = replace(rec, mesh_path=str(tmp_path / "gone.obj"))
    with pytest.raises(InputError, match="not found"):
        grasp_trial(gone, "ours", None, rec.points[:10], GraspStudyConfig(), work_dir=tmp_path / "w")


def test_the_choice_reads_the_candidates_as_seated(scene, monkeypatch):
    """``synthesise(..., seat=)``: the candidates the choice ranks are the seated ones, so a
    candidate the seating leaves deep in the collision shape loses to one it clears."""
    import bigrasp.grasp.study as study
    _, rec, _, _ = scene
    face = [[HALF_X, 0.0, 0.0], [HALF_X, 0.03, 0.02], [-HALF_X, 0.0, 0.0], [-HALF_X, -0.03, 0.02]]  # squeezes
    first = _with(palm_on_face("right", 1.0), 1.0, face)
    second = _with(palm_on_face("right", 1.0), 2.0, face)
    monkeypatch.setattr(study, "optimise_hand_candidates", lambda *a, **k: ([first, second], [{}, {}]))
    cfg = replace(GraspStudyConfig(), pinch_family=False)
    assert study.synthesise(rec, None, np.asarray(face), cfg)[0][0] is first       # by energy among equals
    seen = []

    def seat(per_hand):
        seen.append(per_hand)
        return [[replace(first, penetration=0.01), second]]

    chosen = study.synthesise(rec, None, np.asarray(face), cfg, seat=seat)[0]
    assert len(seen) == 1 and seen[0][0][0] is first and seen[0][0][1] is second
    assert chosen[0] is second


def test_the_least_grip_choice_is_the_first_ranked_pairing_with_fewer_programs(scene, monkeypatch):
    """``select_grasps`` by grip skips the linear programs of pairings that cannot be chosen; its
    choice is ``ranked_pairings``' first on random candidates (finite grips, infinite ones, poses
    too deep, ties of grip and energy, both families), in fewer solves."""
    import bigrasp.grasp.wrench_lp as lp
    _, rec, _, _ = scene
    solves = {"n": 0}
    solve = lp._solve

    def counted(*a, **k):
        solves["n"] += 1
        return solve(*a, **k)
    monkeypatch.setattr(lp, "_solve", counted)
    rng = np.random.default_rng(7)
    cfg = GraspStudyConfig()

    def face(x, n):
        return np.c_[np.full(n, x), rng.uniform(-0.1, 0.1, n), rng.uniform(-0.05, 0.05, n)]

    ranked_n = chosen_n = 0
    for trial in range(12):
        hands = []
        for side, x in (("left", -HALF_X), ("right", HALF_X)):
            base = palm_on_face(side, float(np.sign(x)))
            cands = []
            for k in range(4):
                pts = np.concatenate([face(x, int(rng.integers(0, 4))), face(-x, int(rng.integers(0, 3)))])
                energy = float(rng.choice([1.0, 2.0, rng.uniform(0, 3)]))       # ties of energy
                cands.append(replace(_with(base, energy, pts), family=str(rng.choice(["wrap", "pinch"])),
                                     penetration=float(rng.choice([0.0, 0.0, 0.01]))))
            if trial % 3 == 0:                                                  # an exact tie of grip
                cands.append(replace(cands[0], energy=cands[0].energy))
            hands.append(cands)
        solves["n"] = 0
        ranked = ranked_pairings(hands, rec, cfg)[0]
        ranked_n += solves["n"]
        solves["n"] = 0
        chosen = select_grasps(hands, rec, cfg)
        chosen_n += solves["n"]
        assert len(chosen) == 2 and all(a is b for a, b in zip(chosen, ranked))
    assert chosen_n < ranked_n


def test_with_force_closure_single_a_hand_in_force_closure_is_chosen_first(scene):
    """A thumb-index pinch at two antipodal points cannot resist a torque about the line between
    them (Q1 = 0); four palm points against four index points spread along y can (Q1 > 0). With
    ``force_closure_single`` a single hand's candidates in force closure come first, the opposed
    ones first among them, whatever the grip order says; two hands are left as they are, and a
    grip bound below what the squeeze needs puts it back among the rest."""
    from bigrasp.grasp.study import in_force_closure, pairing_grip

    _, rec, _, _ = scene
    h = HALF_X
    squeeze, pinch, weak = _squeeze_pinch_weak()
    ys = [-0.03, -0.01, 0.01, 0.03]
    wrap = _seated_as(palm_on_face("right", 1.0), 3.0, [[h, y, 0.0] for y in ys] + [[-h, y, 0.0] for y in ys],
                      [[-1.0, 0.0, 0.0]] * 4 + [[1.0, 0.0, 0.0]] * 4,
                      ["right_thumb_distal"] * 4 + ["right_index_distal"] * 4)
    on, off = GraspStudyConfig(), GraspStudyConfig(force_closure_single=False)
    assert on.force_closure_single                     # the default
    assert not in_force_closure(pinch, rec, on) and not in_force_closure(weak, rec, on)
    assert in_force_closure(squeeze, rec, on) and in_force_closure(wrap, rec, on)
    # off: opposed first, then by grip
    assert [c[0] for c in ranked_pairings([[weak, squeeze, pinch]], rec, off)] == [pinch, squeeze, weak]
    # on: the squeeze (force closure, thumb not opposed) before the opposed pinch
    assert [c[0] for c in ranked_pairings([[weak, squeeze, pinch]], rec, on)] == [squeeze, pinch, weak]
    assert select_grasps([[weak, squeeze, pinch]], rec, on)[0] is squeeze
    # an opposed hand in force closure before one that is not opposed
    assert choice_tiers([[weak, squeeze, pinch, wrap]], on, rec) == [[[wrap]], [[squeeze]], [[pinch]], [[weak]]]
    assert select_grasps([[weak, squeeze, pinch, wrap]], rec, on)[0] is wrap
    # the opposition first, force closure within it
    within = replace(on, force_closure_within_opposed=True)
    assert choice_tiers([[weak, squeeze, pinch, wrap]], within, rec) == [[[wrap]], [[pinch]], [[squeeze]], [[weak]]]
    assert select_grasps([[weak, squeeze, pinch]], rec, within)[0] is pinch
    # without the record nothing is known of Q1: the tiers are the default's
    assert choice_tiers([[weak, squeeze, pinch]], on) == [[[pinch]], [[weak, squeeze]]]
    # a grip bound below the squeeze's own: it is not in force closure by that rule
    need = pairing_grip([squeeze], rec, on)
    tight = replace(on, force_closure_grip=0.5 * need)
    assert not in_force_closure(squeeze, rec, tight)
    assert select_grasps([[weak, squeeze, pinch]], rec, tight)[0] is pinch
    # the squeeze with its index contacts drawn off by the closing, and a grip LP that leaves those
    # out (``drawn_off_excluded``): Q1 over its seated contacts is still > 0, but its grip LP cannot
    # hold the weight; with no bound (None) Q1 alone decides
    drawn = replace(squeeze, contact_push=np.array([1.0] * 4 + [-1.0] * 4))
    bounded = replace(on, drawn_off_excluded=True)
    assert pairing_grip([drawn], rec, bounded) == np.inf and pairing_grip([drawn], rec, on) < np.inf
    assert not in_force_closure(drawn, rec, bounded)
    unbounded = replace(bounded, force_closure_grip=None)
    unbounded.validate()
    assert in_force_closure(drawn, rec, unbounded) and not in_force_closure(weak, rec, unbounded)
    assert select_grasps([[weak, drawn, pinch]], rec, bounded)[0] is pinch
    assert select_grasps([[weak, drawn, pinch]], rec, unbounded)[0] is drawn
    # ... but a hand deeper in the object than the choice allows is out, as the grip LP has it
    deep = replace(drawn, penetration=2 * unbounded.select_max_penetration)
    assert not in_force_closure(deep, rec, unbounded)
    # two hands: the same choice as without it
    left = _seated_as(palm_on_face("left", -1.0), 1.0, [[-h, 0.0, 0.0]], [[1.0, 0.0, 0.0]], ["palm"])
    assert select_grasps([[left], [squeeze, pinch]], rec, on)[1] is select_grasps([[left], [squeeze, pinch]], rec, off)[1]
    assert choice_tiers([[left], [squeeze, pinch]], on, rec) == [[[left], [squeeze, pinch]]]
    with pytest.raises(ValueError, match="force_closure_grip"):
        GraspStudyConfig(force_closure_grip=0.0).validate()
