"""The grasp study of paper Sec. 4.4 (Table 1, Fig. 9): contacts -> optimised hands -> lift test -> scores.

One *trial* takes one object and one method's target contacts, optimises the hand(s) with the
ContactGrasp-style optimiser, runs the PyBullet lift test and scores the grasp by success, the
generalised Q1 and agreement with the human annotation. Methods (``targets_for``):

- ``ours``: both hands on given (predicted) contact points;
- ``single``: one right hand on the top region of the single-hand saliency S (paper's baseline);
- ``force_closure`` / ``two_slice``: the grasp-planner baselines of Fig. 9;
- ``annotation``: both hands on the human labels (right = 1, left = 2), an upper-bound reference.

Modes: ``separate`` optimises each hand alone and combines them (the paper, Sec. 3.5);
``joint`` optimises both together (``optimise_bimanual``, our extension).

Interpretations: Q1 is computed over the contacts the simulator reports at the end of the hold,
mapped back to the mesh frame by the object's rise (refined by a few nearest-surface translation
steps, tilt ignored) with inward normals from the nearest sampled point, at most
``q1_contacts_per_hand`` per hand, torques normalised by the object's radius ``rec.scale``; with no
simulated contact it falls back to the optimiser's contacts. ``q1_opt`` is always reported too.
"""
from __future__ import annotations

import itertools
import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from bigrasp.configs import from_mapping, require_positive
from bigrasp.errors import InputError
from bigrasp.grasp.autograsp import AutograspConfig
from bigrasp.grasp.agreement import annotation_agreement, grasp_q1, sim_contacts_in_mesh_frame
from bigrasp.grasp.lift_repeats import cross_sim_lift, repeat_fields, repeat_lifts
from bigrasp.grasp.holdability import GRAVITY, holdable, target_grip, target_hold_force
from bigrasp.grasp.init import bar_seed_count
from bigrasp.grasp.masses import CATEGORY_MASSES, DEFAULT_YCB_SOURCES, object_mass
from bigrasp.grasp.optimise import (families_stackable, optimise_bimanual, optimise_hand_candidates,
                                    optimise_hand_families, optimise_hands_candidates, optimise_hands_with_pinch)
from bigrasp.grasp.pinch import PinchConfig, optimise_pinch_family, pinch_family, pinch_hands
from bigrasp.grasp.planners import (PlannerConfig, force_closure_sampling_targets, salient_seeds, single_hand_targets,
                                    two_slice_split_targets)
from bigrasp.grasp.problem import GraspEnergyWeights, GraspOptConfig
from bigrasp.grasp.quality import Q1Config
from bigrasp.grasp.types import HandGrasp
from bigrasp.grasp.wrench_lp import required_grip, unbalanced_weight
from bigrasp.hands.model import build_hand, hand_joint_names
from bigrasp.hands.urdf import write_urdf
from bigrasp.sim.grip import grip_limits
from bigrasp.sim.lift import LiftConfig, lift_test
from bigrasp.sim.object_body import prepare_object
from bigrasp.sim.placement import SeatConfig, seat_candidates, seat_grasps, thumb_opposed

METHODS: tuple[str, ...] = ("ours", "single", "force_closure", "two_slice", "annotation")
CHECKED = "_checked"   # "<method>_checked": the same targets, the grasp chosen by a simulated check (VerifyConfig)
EVIDENCE_FIELDS = ("lift_rate", "lift_repeats", "lift_agrees", "repeats_feasible", "repeat_outcomes", "mujoco_outcome",
                   "mujoco_success", "mujoco_tilt_deg", "mujoco_rise", "sims_agree", "both_feasible")
TABLE1_NAMES: dict[str, str] = {"single": "single-handed", "ours": "ours",
                                "single_checked": "single-handed + sim check", "ours_checked": "ours + sim check"}


def base_method(method: str) -> str:
    """The method whose targets ``method`` uses: "ours_checked" -> "ours"."""
    return method[: -len(CHECKED)] if method.endswith(CHECKED) else method


def is_checked(method: str) -> bool:
    """Whether ``method`` chooses among the optimiser's candidates by the simulated check."""
    return method.endswith(CHECKED) and base_method(method) in METHODS


def _study_opt() -> GraspOptConfig:
    """The optimiser as the study runs it: the palm pulled onto the targets (``weights.palm`` 1) and
    a 40-step closing phase (``close_steps``, ``weights.closing`` 0.5), GraspIt!'s autograsp as an
    energy. Measured (32 generated test objects, 4 per category, human-annotation targets,
    separate mode, this study's lift test): 9/32 lifts with ContactGrasp's terms alone, 16/32 and
    11/32 (optimiser seeds 0 and 1) with both. With the lift test's library defaults (coarser
    decomposition, no press): 7/32 against 14/32 and 16/32; there the closing phase without the
    palm term gave 6/32 and pulling only the palm's centre 11/32 and 8/32. The fingertip-only poses
    touched the object but wrapped nothing. The cost: on flat faces (a box clamped between two
    palms) the curled fingers leave a smaller patch and the box can turn past the 15 degree limit
    in the hands (it still rises); the library defaults keep ContactGrasp's terms alone."""
    return GraspOptConfig(close_steps=40, exact_distance=True, support_plane=True, init_clear_hull=True,
                          autograsp=AutograspConfig(enabled=True),
                          weights=GraspEnergyWeights(palm=1.0, closing=0.5, force_closure=0.5, contact=10.0,
                                                     penetration=100.0))


@dataclass
class VerifyConfig:
    """A simulated check of the optimiser's candidates before one grasp is chosen: the methods named
    ``<method>_checked`` (``ours_checked``, ``single_checked``), the others never.

    The paper picks the grasp by ContactGrasp's metric alone; here Q1 of the optimiser's contacts.
    The check tries the pairings of each hand's ``top_k`` candidates in that order
    (Q1, then energy) and, of the first ``compare`` to pass ``lifts`` lift tests under perturbation,
    the one with the smallest largest tilt is chosen (``compare=1``: the first to pass): every
    hand's position moved by N(0, ``jitter_m``) per axis and the object ``mass_factor`` times its
    mass, with random draws of their own. A planner that checks its grasp in a physics model before
    executing it, as robots do. The perturbation keeps the check apart from the study's own
    (unperturbed) lift test, but they share the simulator, so a row with the check on is not
    the paper's protocol: the trial rows record it (``verify_tried``, ``verify_passed``) and the
    reports name it. Where no pairing passes, a pinch family is checked next (``pinch``) and then
    fresh rounds of candidates from new seeds (``retries``), and then the unchecked method's grasp
    is taken (``fallback``). Measured on the 80 default test objects (docs/readings.md): ours 69/80 checked
    against 46/80 unchecked (61/80 without the fresh rounds, 59/80 with the first passing pairing,
    59/80 before the pinch family and the fallback); one lift instead of three 48/80 (lucky passes),
    five 67/80, no seeds from above 52/80, 8 candidates per hand instead of 4 worse."""

    lifts: int = 3                 # perturbed lifts a pairing must pass, in a row
    jitter_m: float = 0.003        # m, std of each hand's position perturbation per axis
    mass_factor: float = 1.25      # object mass in the check, times its mass in the study
    max_pairings: int = 16         # pairings tried at most, in the Q1 order
    max_tilt_deg: float | None = None  # the check's tilt limit; None = the lift test's (lift.max_tilt_deg)
    # when no pairing passes (after the pinch family, if on): "unchecked" optimises again as the
    # unchecked method does and takes its choice (a second optimisation, only then); "checked"
    # keeps the pairing that lasted longest among the checked method's own candidates. Measured
    # (docs/readings.md): 58/80 against 59/80 on the generated test objects, 6/11 against 4/11 on the YCB scans.
    fallback: str = "unchecked"
    # the checked methods' optimiser seeds, in place of opt's settings for them: this share
    # approaches from above (opt.init_top_fraction), and this many of each hand's top_k
    # candidates are the best of those (opt.top_k_from_above)
    init_top_fraction: float = 0.25
    top_k_from_above: int = 0
    # when no pairing passes: a second family checked the same way, each hand pinching the two
    # opposite faces nearest its targets from above (``bigrasp.grasp.pinch``; a hand without such
    # faces keeps its candidates), before the fallback. Measured (docs/readings.md, with the unchecked
    # fallback): 59/80 against 58/80 on the generated test objects, 8/11 against 6/11 on the YCB
    # scans (the screwdriver, the hammer and the bleach bottle lift by a pinch)
    pinch: bool = True
    # passing pairings compared (the first ``compare`` to pass; the smallest largest tilt wins);
    # 1 = the first to pass. Measured (docs/readings.md): 61/80 at 2 against 59/80 at 1 (2 objects gained,
    # none lost: grasps that passed with a tilt near the limit), at 23 s of check per trial against 12.5 s
    compare: int = 2
    pinch_faces: PinchConfig = field(default_factory=PinchConfig)
    # when still no pairing passes (after the pinch family): rounds of fresh candidates, each hand
    # optimised again from new seeds (opt.seed + 1, + 2, ...) and checked the same way, then its
    # pinch family from those seeds; 0 = none. Measured (docs/readings.md): of the 14 test objects where
    # nothing passed, 9 lift with 3 rounds (1 without); rounds 4-6 found nothing more
    retries: int = 3
    # the check's lifts end once the object lies on the ground out of the hands' reach
    # (LiftConfig.stop_when_dropped): such a lift can only fail, so the choice is the same, sooner
    stop_when_dropped: bool = True

    def validate(self) -> None:
        self.pinch_faces.validate()
        if self.retries < 0:
            raise ValueError(f"verify.retries must be >= 0, got {self.retries}")
        if self.lifts < 1 or self.max_pairings < 1 or self.compare < 1:
            raise ValueError(f"verify.lifts, verify.max_pairings and verify.compare must be >= 1, got "
                             f"{self.lifts}, {self.max_pairings} and {self.compare}")
        if not 0.0 <= self.init_top_fraction <= 1.0 or self.top_k_from_above < 0:
            raise ValueError(f"verify.init_top_fraction must be in [0, 1] and verify.top_k_from_above >= 0, "
                             f"got {self.init_top_fraction} and {self.top_k_from_above}")
        if self.fallback not in ("checked", "unchecked"):
            raise ValueError(f"verify.fallback must be 'checked' or 'unchecked', got {self.fallback!r}")
        if self.max_tilt_deg is not None and self.max_tilt_deg <= 0:
            raise ValueError(f"verify.max_tilt_deg must be > 0 or null, got {self.max_tilt_deg}")
        if not self.jitter_m >= 0 or not self.mass_factor > 0:      # NaN fails both
            raise ValueError(f"verify.jitter_m must be >= 0 and verify.mass_factor > 0, got "
                             f"{self.jitter_m} and {self.mass_factor}")
        if self.compare > self.max_pairings:
            raise ValueError(f"verify.compare ({self.compare}) exceeds verify.max_pairings ({self.max_pairings}): "
                             f"no more pairings than that can be compared")


@dataclass
class GraspStudyConfig:
    """Settings of one study trial. Defaults differ from the component libraries' only where noted:
    the optimiser's palm term and closing phase (``_study_opt``),
    the targets (facing up dropped, one patch per hand: ``facing_targets``, ``patch_targets``),
    the optimiser's surface (record samples plus a ground grid) and the choice among the
    optimiser's ``top_k`` candidates by Q1 (``select_by_q1``)."""

    opt: GraspOptConfig = field(default_factory=_study_opt)
    lift: LiftConfig = field(default_factory=LiftConfig)
    q1: Q1Config = field(default_factory=Q1Config)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    mode: str = "separate"                 # "separate" (the paper) | "joint" (our extension)
    masses: dict[str, float] = field(default_factory=lambda: dict(CATEGORY_MASSES))
    ycb_sources: str | None = DEFAULT_YCB_SOURCES
    contact_points_per_hand: int = 32      # targets subsampled to at most this many per hand
    max_target_normal_z: float | None = 0.7  # targets facing up more steeply are dropped (``facing_targets``)
    min_targets: int = 8                   # ... unless fewer than this would remain
    target_patch_radius: float | None = 0.05  # m; every method's targets cut to one hand-sized patch (``patch_targets``)
    # the single-handed baseline's region (``planners.single_hand_targets``): the samples of S's top
    # quantile within this radius of its most salient point, at most this many nearest it; one
    # hand-sized patch as every method's (``target_patch_radius``), subsampled afterwards to
    # ``contact_points_per_hand``. Chosen on the validation split (docs/grasp_synthesis.md).
    single_target_radius: float = 0.05     # m
    single_target_max_points: int = 256
    # with single_target_holdable, the patch is centred on the most salient of ``salient_seeds``
    # (the salient region's samples, most salient first, single_target_seed_spacing apart, at most
    # single_target_max_seeds) whose targets, as the trial uses them (``trial_targets``), are
    # holdable: a contact of each needs at most the lift test's fingertip_force
    # (``holdability.target_hold_force`` at the object's mass); where none is, the most salient
    # point's patch, as without it (``single_targets``). Chosen on the validation split
    # (docs/grasp_synthesis.md, "The single hand's patch within its salient region")
    single_target_holdable: bool = True
    single_target_seed_spacing: float = 0.01   # m
    single_target_max_seeds: int = 64
    # N a contact the patch must hold the object with; None: the lift test's ``fingertip_force``.
    # 4 N, on the 16 validation objects whose patch moves (seeds 16 and 19, a rule set before the
    # runs): lifted 8/32 against 5/32, Q1 > 0 14 against 9, but 2 infeasible starts against 0 (a
    # patch on the face the object rests on): an option
    single_target_force: float | None = None
    # m; with it, each patch of that search drops its targets on the face the object rests on
    # (``off_support``: within this height of its lowest sample, facing down); None: kept. With
    # 4 N and 3 mm, on the 23 validation objects whose patch changes (fresh seeds 22 and 25, a rule
    # set before the runs): lifted 16/46 against 9/46, Q1 > 0 21 against 18, no infeasible start;
    # not the default until the test run it needs is made (docs/grasp_synthesis.md)
    single_target_support_band: float | None = None
    surface_points: int = 512              # object samples the optimiser sees (drawn from the record)
    q1_contacts_per_hand: int = 12
    select_by_q1: bool = True              # separate/single: pick among the optimiser's top_k (by ``select_by``)
    # the ranking of the pairings of the hands' candidates: "grip" (the normal force the pooled
    # contacts need to hold the weight, ``wrench_lp.required_grip``, poses deeper than
    # ``select_max_penetration`` last), "q1" (Q1 of the pooled contacts) or "energy"
    select_by: str = "grip"
    select_max_penetration: float = 0.002  # m
    # with the lift test on, the choice sees every candidate seated on the simulator's collision
    # shape, with the contacts and overlap it has there (``sim.placement.seat_candidates``)
    select_seated: bool = True
    # the chosen pairing is seated again as a pair (each hand against the other too); where that
    # leaves a hand deeper than the lift test starts (``lift.max_start_penetration``: the hands
    # into each other, which the hands' own capsules did not show), the next pairings in the
    # choice's order are seated instead, up to this many pairings in all (1 = the first only).
    # Kinematic, as the seated choice: nothing is stepped and no lift is tried
    pair_seat_tries: int = 8
    # the choice by grip first among the pairings whose every hand's thumb opposes another of its
    # parts on the seated contacts (``sim.placement.thumb_opposed``); where none of those can hold
    # the weight, among all pairings
    prefer_opposed: bool = False
    # a single hand's choice among its candidates whose thumb opposes another of its parts on the
    # seated contacts, wherever one does (whatever their grip): one hand holds nothing without its
    # thumb's opposition, two can clamp with their palms, so two-hand choices are left as they are.
    # On validation (single-handed, optimiser seeds 0 and 1): thumb opposed 40/48 against 33/48,
    # lifted 13/48 against 12/48 (no single-hand grasp without the thumb's opposition lifted).
    # The pairs seated in the choice's place and the checked methods' trials take those candidates
    # first too, then the rest (``choice_tiers``)
    opposed_single: bool = True
    # a single hand's choice first among its candidates in force closure: Q1 > 0 of the candidate's
    # own seated contacts (``agreement.grasp_q1``, as ``select_by: q1`` reads them) and a grip of at
    # most ``force_closure_grip`` object weights a contact (``pairing_grip``); thumb-opposed ones
    # first among those, then the opposed, then the rest (``choice_tiers``). Off: the opposition,
    # then the grip. Two-hand choices are left as they are. The grip bound was read off the
    # validation split's every-pairing lifts (single-handed, 48 objects, seed 0). On validation
    # (48 objects, optimiser seeds 0 and 10, by a rule set before the runs): lifted 48/96 against
    # 47/96, Q1 > 0 on 49 against 43 chosen grasps, thumb opposed 89 against 93
    force_closure_single: bool = True
    # None: no grip bound, Q1 > 0 and the hand clear of the object (``pairing_clear``). On fresh
    # validation seeds 16 and 19 (a rule set before the runs): Q1 > 0 on 52 against 45 of 96, lifted
    # 39 against 40 (cad_017 lost), thumb opposed 93 both: one lift short of the rule, an option
    force_closure_grip: float | None = 4.0
    # with it, the thumb's opposition still first: force closure orders the candidates within the
    # opposed tier and within the rest, instead of coming before the opposition. On the same
    # validation runs: lifted 47/96, Q1 > 0 on 46, thumb opposed 93 (the rule asked for at least 48)
    force_closure_within_opposed: bool = False
    # where none of a single hand's seated candidates has its thumb opposed, up to this many fresh
    # batches (the optimiser's seeds of opt.seed + 1, + 2, ..., with their pinch family) join its
    # candidates until one has; 0 = none. Needs seated candidates (the simulated study). On
    # validation (single-handed, seeds 0 and 1): thumb opposed 45/48 against 40/48, lifted 16/48
    # against 13/48, no lift lost; the retried hands' synthesis takes 5-20 s longer
    opposed_retries: int = 2
    # in those fresh batches, where the targets have no pinch whose faces both lie
    # ``verify.pinch_faces.min_height`` (a pad's radius) above the support, the pinch family seeks
    # one at this height instead (m; 0 = not): the top edges of a part lying flat, which a pad can
    # press only from above them. On validation tool_017 (a wrench 9 mm thick) has no opposed
    # candidate after both batches without it; with it, seeds 1 and 2 each give one flat pinch with
    # the thumb opposed (it drops). Only hands with no opposed candidate run these batches
    opposed_flat_pinch: float = 0.003
    # where the chosen grasp needs more than ``retry_grip_above`` object weights a contact to hold the
    # weight (``pairing_grip``) though its hands' targets, every target point a contact, need at most
    # that (``holdability.target_grip``), up to this many fresh batches (the optimiser's seeds after
    # those of ``opposed_retries``, with their pinch families) join every hand's candidates, one at
    # a time, until the choice needs at most that; 0 = none. The same rule for one hand and two.
    # Needs seated candidates (the simulated study). On validation (48 objects, optimiser seeds 0
    # and 1, by a rule set before the runs): ours 87/96 against 82/96 (none lost), single-handed
    # 36/96 against 30/96 (1 lost); it ran in 18 of the 96 trials a seed, which took 2-3 times as long
    grip_retries: int = 2
    retry_grip_above: float = 1.0
    # the choice's grip LP (``pairing_grip``) leaves out every seated contact that its finger's
    # closing draws off the object (``sim.placement.closing_push`` below ``drawn_off_below``): the
    # grip closes that link away, so the contact carries nothing once the lift test grips (a
    # finger's back under a rim, say). The palm's contacts stay (the arm holds it). Off: every
    # seated contact may carry force, as the LP alone assumes. On validation (seed 0) all 48 trials
    # ended as without it: 45 of the 48 chosen grasps have no such contact
    drawn_off_excluded: bool = False
    drawn_off_below: float = -0.25
    # among pairings that cannot hold the weight at all (inf grip: the LP's point contacts cannot
    # balance it), those that leave less of it unbalanced with at most ``unbalanced_bound``
    # weights a contact come first (``pairing_unbalanced``), before the family and energy
    # tie-breaks. Most single-hand candidates are such (193 of 220 on validation), and some of
    # them lift (4): every pairing lifted (scripts/lift_every_pairing.py, docs/grasp_synthesis.md),
    # the within-object AUC of the order rose from 0.90 to 0.945 for one hand (0.82 to 0.83 for two)
    rank_unholdable: bool = True
    unbalanced_bound: float = 5.0
    # each hand's candidates include the pinch family (``bigrasp.grasp.pinch``: thumb on one face of
    # a thin part, index and middle on the other, from above) wherever its targets have two such faces
    pinch_family: bool = True
    ground_points: int = 256               # support-plane samples added to the optimiser's surface; 0 = none
    ground_margin: float = 0.15            # m the plane samples reach beyond the object's footprint
    annotation_patch_radius: float | None = None  # m; "annotation" targets: one patch of each label
    hand_cache_dir: str | None = None      # hand URDFs; None = <work_dir>/../_hands
    lift_repeats: int = 0                  # extra lifts of the chosen grasp, perturbed (``grasp.lift_repeats``); 0 = none
    lift_jitter_m: float = 0.002           # m, the most each hand moves in those lifts
    lift_jitter_deg: float = 2.0           # deg, the most each hand turns in those lifts
    cross_sim: bool = False                # the chosen grasp lifted in MuJoCo too (``sims_agree``)
    seat: SeatConfig = field(default_factory=SeatConfig)  # simulated grasps seated on the collision shape first
    verify: VerifyConfig = field(default_factory=VerifyConfig)  # the *_checked methods' simulated check
    seed: int = 0

    def validate(self) -> None:
        if self.mode not in ("separate", "joint"):
            raise ValueError(f"mode must be 'separate' or 'joint', got {self.mode!r}")
        if self.select_by not in ("grip", "q1", "energy"):
            raise ValueError(f"grasp.study.select_by must be 'grip', 'q1' or 'energy', got {self.select_by!r}")
        require_positive(self, "grasp.study", ("contact_points_per_hand", "surface_points", "q1_contacts_per_hand",
                                               "min_targets", "pair_seat_tries", "single_target_radius",
                                               "single_target_max_points", "single_target_seed_spacing",
                                               "single_target_max_seeds"))
        require_positive(self, "grasp.study", ("ground_points", "lift_repeats", "lift_jitter_m", "lift_jitter_deg",
                                               "opposed_retries", "opposed_flat_pinch", "grip_retries"),
                         allow_zero=True)
        require_positive(self, "grasp.study", ("select_max_penetration", "ground_margin", "seed"), allow_zero=True)
        require_positive(self, "grasp.study", ("unbalanced_bound", "retry_grip_above"), ("force_closure_grip",))
        require_positive(self, "grasp.study", (), ("target_patch_radius", "annotation_patch_radius", "single_target_force",
                                                   "single_target_support_band"))
        if not -1.0 <= self.drawn_off_below <= 1.0:
            raise ValueError(f"grasp.study.drawn_off_below must be a cosine in [-1, 1], got {self.drawn_off_below}")
        if self.max_target_normal_z is not None and not -1.0 <= self.max_target_normal_z <= 1.0:
            raise ValueError(f"grasp.study.max_target_normal_z must be in [-1, 1] or null, got {self.max_target_normal_z}")
        self.opt.validate()
        self.q1.validate()
        self.planner.validate()
        self.lift.validate()
        self.seat.validate()
        self.verify.validate()
        if self.verify.top_k_from_above > self.opt.top_k:
            raise ValueError(f"verify.top_k_from_above ({self.verify.top_k_from_above}) exceeds opt.top_k "
                             f"({self.opt.top_k})")


def study_config(grasp: dict) -> GraspStudyConfig:
    """The ``grasp`` config group's trial settings: ``grasp.study`` with the group's ``mode``."""
    return from_mapping(GraspStudyConfig, {**grasp.get("study", {}), "mode": grasp.get("mode", "separate")},
                        "grasp.study")


# --- targets ---------------------------------------------------------------------------------

def _label_points(rec, label: int, radius: float | None) -> np.ndarray:
    """The points labelled ``label``; with ``radius``, only those within it of the labelled point
    nearest the label's centroid (one hand-sized patch, as a contact point set rather than a region)."""
    pts = np.asarray(rec.points, float)[np.asarray(rec.labels).reshape(-1) == label]
    if len(pts) == 0:
        raise InputError(rec.id, f"no points carry the human label {label}")
    return patch_targets(pts, radius, min_keep=0)


def targets_for(method: str, rec, contacts: dict | None = None, rng: np.random.Generator | None = None,
                cfg: GraspStudyConfig | None = None) -> tuple[np.ndarray | None, np.ndarray]:
    """(left (k, 3) or None, right (m, 3)) target contacts of ``method`` on ``rec`` (metres, mesh frame)."""
    rng = rng or np.random.default_rng(0)
    cfg = cfg or GraspStudyConfig()
    planner = cfg.planner
    asked, method = method, base_method(method)
    pts, nrm, com = np.asarray(rec.points, float), np.asarray(rec.normals, float), np.asarray(rec.center, float)
    if method == "ours":
        if contacts is None or "left" not in contacts or "right" not in contacts:
            raise InputError(rec.id, "method 'ours' needs contacts {'left': (k, 3), 'right': (k, 3)}")
        return (np.asarray(contacts["left"], float).reshape(-1, 3),
                np.asarray(contacts["right"], float).reshape(-1, 3))
    if method == "single":
        right = single_targets(rec, cfg)
        if len(right) == 0:
            raise InputError(rec.id, "the single-hand saliency gives no target region")
        return None, right
    if method == "force_closure":
        return force_closure_sampling_targets(pts, nrm, rng, com, planner)
    if method == "two_slice":
        return two_slice_split_targets(pts, nrm, rng, com, planner)
    if method == "annotation":
        r = cfg.annotation_patch_radius
        return _label_points(rec, 2, r), _label_points(rec, 1, r)
    raise InputError("method", f"unknown method {asked!r}; expected one of {', '.join(METHODS)}, "
                               f"each optionally with the suffix {CHECKED!r}")


def single_targets(rec, cfg: GraspStudyConfig) -> np.ndarray:
    """The single-handed baseline's targets (k, 3) on ``rec``: the patch of S around its most
    salient point (``planners.single_hand_targets``); with ``cfg.single_target_holdable``, around
    the most salient seed of S's salient region whose patch can carry the object (see the
    config), that patch where none can. Human preference chooses the region, the holdability the
    patch within it."""
    pts = np.asarray(rec.points, float)
    patch = lambda seed=None: single_hand_targets(pts, rec.saliency, radius=cfg.single_target_radius,  # noqa: E731
                                                  max_points=cfg.single_target_max_points, seed=seed)
    first = patch()
    if not cfg.single_target_holdable or len(first) == 0:
        return first
    mass, _ = record_mass(rec, cfg)
    if mass is None:                                # the simulator's density: no mass to hold here
        return first
    tree = cKDTree(pts)
    force = cfg.lift.fingertip_force if cfg.single_target_force is None else cfg.single_target_force
    limit = force / (float(mass) * GRAVITY)                            # object weights a contact
    for seed in salient_seeds(pts, rec.saliency, spacing=cfg.single_target_seed_spacing,
                              max_seeds=cfg.single_target_max_seeds):
        cand = patch(seed)
        if cfg.single_target_support_band is not None:
            cand = off_support(cand, rec, cfg.single_target_support_band, tree)
        if len(cand) == 0:
            continue
        used = trial_targets(cand, rec, cfg, np.random.default_rng(cfg.seed))
        grip = target_grip([used], pts, rec.normals, rec.center, mu=cfg.q1.mu, n_edges=cfg.q1.n_edges,
                           tree=tree, stop_above=limit)
        if grip <= limit:
            return cand
    return first


def off_support(points: np.ndarray, rec, band: float, tree: cKDTree | None = None) -> np.ndarray:
    """The target points (k, 3) less those on the face the object rests on: within ``band`` (m) of
    its lowest sample and facing down (the nearest record sample's outward normal below -0.7). No
    hand reaches under an object standing on the table, though a hold check counts those points as
    contacts that push it up."""
    points = np.asarray(points, float).reshape(-1, 3)
    if len(points) == 0:
        return points
    pts = np.asarray(rec.points, float)
    tree = tree or cKDTree(pts)
    normal_z = np.asarray(rec.normals, float)[tree.query(points)[1], 2]
    on = (points[:, 2] - pts[:, 2].min() < band) & (normal_z < -0.7)
    return points[~on]


def record_mass(rec, cfg: GraspStudyConfig) -> tuple[float | None, str]:
    """(kg or None, source) of the object a trial lifts: ``rec.mass`` where the record carries one
    (``bigrasp predict --mass`` or a sidecar), else ``masses.object_mass`` from the YCB table or
    ``cfg.masses`` by category."""
    return object_mass(rec.mesh_path, rec.category, cfg.masses, cfg.ycb_sources,
                       given=getattr(rec, "mass", None), given_source=getattr(rec, "mass_source", "user"))


def trial_targets(points: np.ndarray, rec, cfg: GraspStudyConfig, rng: np.random.Generator) -> np.ndarray:
    """A method's targets (k, 3) as a trial uses them: those facing up dropped (``facing_targets``),
    one hand-sized patch (``patch_targets``), at most ``cfg.contact_points_per_hand`` drawn with
    ``rng`` (``subsample``)."""
    points = np.asarray(points, float).reshape(-1, 3)
    points = facing_targets(points, rec, cfg.max_target_normal_z, cfg.min_targets)
    points = patch_targets(points, cfg.target_patch_radius, cfg.min_targets)
    return subsample(points, cfg.contact_points_per_hand, rng)


def facing_targets(points: np.ndarray | None, rec, max_normal_z: float | None, min_keep: int
                   ) -> np.ndarray | None:
    """The target points (k, 3) whose outward surface normal (of the nearest record sample) has a
    z component of at most ``max_normal_z``; all of them if fewer than ``min_keep`` would remain.

    A hand resting on an upward-facing surface (a lid, the top of a rim, the upper face of a tool
    lying flat) can only press down on it: those targets draw the palm onto the top, the object is
    then held by the other hand alone and tilts, or not held at all. Dropping them keeps the hand
    on the part of its region it can squeeze or wrap (the sides, the underside of a handle). The
    same rule applies to every method's targets. Measured (32 test objects, 4 per category,
    predicted contacts, two optimiser seeds): see docs/readings.md."""
    if points is None or max_normal_z is None or len(points) == 0:
        return points
    nearest = cKDTree(np.asarray(rec.points, float)).query(points)[1]
    normal_z = np.asarray(rec.normals, float)[nearest, 2]
    keep = normal_z <= max_normal_z
    return points[keep] if keep.sum() >= min_keep else points


def patch_targets(points: np.ndarray | None, radius: float | None, min_keep: int) -> np.ndarray | None:
    """The target points (k, 3) within ``radius`` of the target nearest their centroid: one
    hand-sized patch. All of them when ``radius`` is None or fewer than ``min_keep`` would remain.

    A contact set from K-means can span more than a hand covers (half a pan's rim, a whole
    handle); the optimiser's attraction then pulls the hand to the set's centroid, which for an
    arc lies in the air. Measured: see docs/readings.md."""
    if points is None or radius is None or len(points) == 0:
        return points
    centre = points[np.argmin(np.linalg.norm(points - points.mean(0), axis=1))]
    keep = np.linalg.norm(points - centre, axis=1) <= radius
    return points[keep] if keep.sum() >= min_keep else points


def subsample(points: np.ndarray | None, k: int, rng: np.random.Generator) -> np.ndarray | None:
    """At most ``k`` of the rows of ``points`` (N, 3), drawn without replacement."""
    if points is None or len(points) <= k:
        return points
    return points[np.sort(rng.choice(len(points), size=k, replace=False))]


# --- hands -----------------------------------------------------------------------------------

_URDFS: dict[str, dict[str, Path]] = {}


def hand_urdfs(cache_dir: str | Path) -> dict[str, Path]:
    """Right and left hand URDFs, written once per process into ``cache_dir``."""
    key = str(Path(cache_dir).resolve())
    if key not in _URDFS or not all(p.is_file() for p in _URDFS[key].values()):
        _URDFS[key] = {s: write_urdf(build_hand(s), Path(key) / f"{s}_hand.urdf") for s in ("right", "left")}
    return _URDFS[key]


def ground_samples(points: np.ndarray, n: int, margin: float, clearance: float = 0.006
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(n', 3) grid points on the support plane z = min z of ``points`` around their footprint, with
    normals +z, except those within ``clearance`` of an object sample. Added to the optimiser's
    object surface (as non-contact surface, being far from every target) so that its penetration
    and repulsion terms keep the hands above the table the object stands on in the lift test; the
    optimiser itself knows no table."""
    lo, hi = points[:, :2].min(0) - margin, points[:, :2].max(0) + margin
    side = np.sqrt(np.prod(hi - lo) / max(n, 1))
    xs, ys = (np.arange(a + side / 2, b, side) for a, b in zip(lo, hi))
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    g = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, points[:, 2].min())], axis=1)
    # no plane samples under the object's base: there the object's own samples must decide inside/outside
    g = g[cKDTree(points).query(g)[0] > clearance]
    return g, np.tile([0.0, 0.0, 1.0], (len(g), 1))


def optimiser_surface(rec, cfg: GraspStudyConfig) -> tuple[np.ndarray, np.ndarray]:
    """(points, outward normals): ``cfg.surface_points`` of the record's samples plus the ground grid."""
    rng = np.random.default_rng(cfg.seed)
    pts, nrm = np.asarray(rec.points, float), np.asarray(rec.normals, float)
    keep = np.sort(rng.choice(len(pts), size=min(cfg.surface_points, len(pts)), replace=False))
    pts, nrm = pts[keep], nrm[keep]
    if cfg.ground_points > 0:
        g, gn = ground_samples(np.asarray(rec.points, float), cfg.ground_points, cfg.ground_margin)
        pts, nrm = np.concatenate([pts, g]), np.concatenate([nrm, gn])
    mesh = optimiser_mesh(rec) if cfg.opt.exact_distance else None
    return (pts, nrm) if mesh is None else (pts, nrm, mesh)


_MESHES: dict[str, object] = {}


def optimiser_mesh(rec):
    """The record's mesh for the optimiser's exact distance (``GraspOptConfig.exact_distance``), in
    the record's frame and metres, loaded once per file and process; None without a mesh file."""
    path = getattr(rec, "mesh_path", None)
    if not path or not Path(path).is_file():
        return None
    key = f"{Path(path).resolve()}:{Path(path).stat().st_mtime_ns}"
    if key not in _MESHES:
        import trimesh

        if len(_MESHES) > 4:                  # the trials run object by object: keep a few
            _MESHES.clear()
        _MESHES[key] = trimesh.load(path, force="mesh", process=True)
    return _MESHES[key]


def candidate_seating(mesh_path, urdfs: dict, cfg: GraspStudyConfig, *, lift: LiftConfig | None = None,
                      mass: float | None = None):
    """The ``seat`` argument of ``synthesise`` as the lift test will see the grasps: each hand's
    candidates seated on the collision shape of ``lift`` (default ``cfg.lift``) by
    ``sim.placement.seat_candidates``; None when ``cfg.select_seated`` or seating is off."""
    if not (cfg.select_seated and cfg.seat.enabled):
        return None
    lift = cfg.lift if lift is None else lift
    return lambda per_hand: seat_candidates(mesh_path, per_hand, urdfs, lift, mass=mass, cfg=cfg.seat)


def synthesise(rec, left, right, cfg: GraspStudyConfig, seat=None) -> tuple[list[HandGrasp], float, dict, list | None]:
    """One grasp synthesis as ``bigrasp run`` and ``predict --grasp`` run it: each hand's candidate
    batch (and its pinch family), then the choice among their pairings (``ranked_pairings``).
    ``seat`` (optional) maps each hand's candidates to the same seated on the simulator's collision
    shape (``sim.placement.seat_candidates``) before the choice; a single hand none of whose seated
    candidates has its thumb opposed gets fresh batches first (``cfg.opposed_retries``), and hands
    whose chosen grasp needs more grip than their targets would get more (``cfg.grip_retries``). Returns
    the grasps (left first when present), their total energy, per-term energies and each hand's
    best-first candidates (None in joint mode, which pairs the hands itself)."""
    obj, com = optimiser_surface(rec, cfg), np.asarray(rec.center, float)
    if left is not None and cfg.mode == "joint":
        gl, gr, terms = optimise_bimanual(left, right, obj, cfg.opt, com=com)
        return [gl, gr], terms["total"], terms, None
    if left is not None and cfg.mode != "separate":
        raise InputError("mode", f"expected 'separate' or 'joint', got {cfg.mode!r}")
    if left is not None:   # both hands, each alone, in one stacked batch (same result as two calls)
        per_hand = _two_hand_candidates(rec, left, right, obj, com, cfg)
    else:
        per_hand = [_one_hand_candidates(rec, right, obj, com, cfg)]
    grasps = None
    if seat is not None:
        per_hand, used = seat(per_hand), 0
        if left is None and cfg.opposed_single:
            candidates, used = _until_opposed(rec, right, obj, com, cfg, per_hand[0], seat)
            per_hand = [candidates]
        per_hand, grasps = _until_grip(rec, left, right, obj, com, cfg, per_hand, seat, first_seed=1 + used)
    if grasps is None:
        grasps = select_grasps(per_hand, rec, cfg) if cfg.select_by_q1 else [c[0] for c in per_hand]
    return grasps, sum(g.energy for g in grasps), {f"{g.side}/total": g.energy for g in grasps}, per_hand


def _until_opposed(rec, right, obj, com, cfg: GraspStudyConfig, candidates: list[HandGrasp], seat
                   ) -> tuple[list[HandGrasp], int]:
    """A single hand's seated ``candidates`` with up to ``cfg.opposed_retries`` fresh batches (the
    seeds of opt.seed + 1, + 2, ..., each with its pinch family, seated) joined while none of them
    has its thumb opposed: it cannot hold by itself. Unknown contact links count as opposed.
    Returns the candidates and the number of fresh batches run."""
    used = 0
    for k in range(1, cfg.opposed_retries + 1):
        if not all(thumb_opposed(g) is False for g in candidates):
            break
        candidates = candidates + seat(_fresh_batch(rec, None, right, obj, com, cfg, k, cfg.opposed_flat_pinch))[0]
        used = k
    return candidates, used


def _until_grip(rec, left, right, obj, com, cfg: GraspStudyConfig, per_hand: list[list[HandGrasp]], seat,
                first_seed: int = 1) -> tuple[list[list[HandGrasp]], list[HandGrasp] | None]:
    """Every hand's seated candidates ``per_hand`` with up to ``cfg.grip_retries`` fresh batches
    (the seeds of opt.seed + ``first_seed``, + 1, ...: both hands' batches for two, as the first,
    seated) joined while the choice (``select_grasps``) needs more than ``cfg.retry_grip_above``
    weights a contact, wherever the targets ``left`` (None for one hand) and ``right``, every point
    a contact, need at most that (``holdability.target_grip``): the targets could carry the
    weight and the grasp does not. Returns the candidates and the choice among them (None where
    the rule is off)."""
    if cfg.grip_retries <= 0 or not cfg.select_by_q1 or cfg.select_by != "grip":
        return per_hand, None
    tree = cKDTree(np.asarray(rec.points, float))
    bound = cfg.retry_grip_above
    chosen = select_grasps(per_hand, rec, cfg)
    if pairing_grip(chosen, rec, cfg, tree) <= bound:
        return per_hand, chosen
    need = target_grip([left, right], rec.points, rec.normals, rec.center, mu=cfg.q1.mu, n_edges=cfg.q1.n_edges,
                       tree=tree, stop_above=bound)
    if not need <= bound:
        return per_hand, chosen
    for k in range(cfg.grip_retries):
        batch = seat(_fresh_batch(rec, left, right, obj, com, cfg, first_seed + k))
        per_hand = [mine + new for mine, new in zip(per_hand, batch)]
        chosen = select_grasps(per_hand, rec, cfg)
        if pairing_grip(chosen, rec, cfg, tree) <= bound:
            break
    return per_hand, chosen


def _fresh_batch(rec, left, right, obj, com, cfg: GraspStudyConfig, k: int, flat_pinch: float = 0.0
                 ) -> list[list[HandGrasp]]:
    """Every hand's candidates (unseated) from the optimiser's seed opt.seed + ``k``: both hands'
    batches where ``left`` is given, else the single hand's (``flat_pinch``: ``_one_hand_candidates``)."""
    fresh = replace(cfg, opt=replace(cfg.opt, seed=cfg.opt.seed + k))
    if left is not None:
        return _two_hand_candidates(rec, left, right, obj, com, fresh)
    return [_one_hand_candidates(rec, right, obj, com, fresh, flat_pinch=flat_pinch)]


def _one_hand_candidates(rec, right, obj, com, cfg: GraspStudyConfig, flat_pinch: float = 0.0) -> list[HandGrasp]:
    """A single hand's candidates: its wrap batch, then (``cfg.pinch_family``, where its targets
    have a pinch; with ``flat_pinch`` > 0, where they have none, one whose faces lie that high:
    ``opposed_flat_pinch``) the pinch family's, both optimised in one stacked pass
    (``optimise.optimise_hand_families``): the same candidates as one batch after the other,
    about 1.5-2.5 s sooner on these cores."""
    pinch = _pinch_setup([("right", right)], rec, com, cfg)[0] if cfg.pinch_family else None
    if pinch is None and cfg.pinch_family and flat_pinch > 0:
        faces = replace(cfg.verify.pinch_faces, min_height=min(flat_pinch, cfg.verify.pinch_faces.min_height))
        pinch = _pinch_setup([("right", right)], rec, com, replace(cfg, verify=replace(cfg.verify, pinch_faces=faces)))[0]
    if pinch is None:
        return optimise_hand_candidates("right", right, obj, cfg.opt, com=com)[0]
    (grasps, _), (pinched, _) = optimise_hand_families("right", [(right, cfg.opt), pinch], obj, com=com)
    return grasps + [replace(g, family="pinch") for g in pinched]


def _two_hand_candidates(rec, left, right, obj, com, cfg: GraspStudyConfig) -> list[list[HandGrasp]]:
    """Both hands' candidates, each hand alone: their wrap batches in one stacked batch, then
    (``cfg.pinch_family``) each hand's pinch family. Where both hands' targets have a pinch, all
    four batches run in one stacked pass (``optimise.optimise_hands_with_pinch``: the same
    candidates as one pair of batches after the other)."""
    pinch = _pinch_setup([("left", left), ("right", right)], rec, com, cfg) if cfg.pinch_family else [None, None]
    if all(p is not None for p in pinch) and families_stackable([cfg.opt, pinch[1][1]]):
        wl, wr, pl, pr = optimise_hands_with_pinch(left, right, pinch[0][0], pinch[1][0], obj, cfg.opt, pinch[1][1],
                                                   com=com)
        return [wl[0] + [replace(g, family="pinch") for g in pl[0]],
                wr[0] + [replace(g, family="pinch") for g in pr[0]]]
    per_hand = [c[0] for c in optimise_hands_candidates(left, right, obj, cfg.opt, com=com)]
    return [c + (p or []) for c, p in zip(per_hand, optimise_pinch_family(["left", "right"], pinch, obj, com))]


def _pinch_opt_budget(cfg: GraspStudyConfig) -> GraspOptConfig:
    """The pinch family's optimiser budget, a quarter of the main batch's: half its seeds (of the
    main batch less its seeds across the bar, which the pinch family has none of), ``pinch_opt``'s
    doubled steps halved."""
    n_main = cfg.opt.n_init - bar_seed_count(cfg.opt.init_bar_fraction, cfg.opt.init_top_fraction, cfg.opt.n_init)
    return replace(cfg.opt, n_init=max(8, n_main // 2), steps=max(1, cfg.opt.steps // 2),
                   top_k=max(1, cfg.opt.top_k - cfg.opt.top_k_bar))


def _pinch_setup(sides, rec, com, cfg: GraspStudyConfig) -> list[tuple[np.ndarray, GraspOptConfig] | None]:
    """Per (side, targets): the pinch family's (two face points, optimiser config) at the study's
    budget (``pinch.pinch_family``), or None where the targets have no pinch."""
    return pinch_family(sides, rec.points, rec.normals, _pinch_opt_budget(cfg), cfg.verify.pinch_faces, com)


_GEOMETRY: dict[str, object] = {}


def hands_overlap(combo: list[HandGrasp], cache: dict | None = None) -> float:
    """The deepest overlap (m) of two hands' collision capsules and palm spheres; 0 for one hand.
    Separate synthesis optimises each hand without the other, so a pairing can put them into each
    other (the lift test then calls it infeasible). ``cache`` (optional, a dict) keeps each grasp's
    posed capsules across calls (keyed by the grasp object: for the pairings of one choice)."""
    if len(combo) < 2:
        return 0.0
    from bigrasp.grasp.geometry import segment_distance

    (a0, a1, ra), (b0, b1, rb) = (_posed_capsules(g, cache) for g in combo[:2])
    d = segment_distance(a0[:, None], a1[:, None], b0[None], b1[None])
    return float(torch.relu(ra[:, None] + rb[None] - d).max())


def _posed_capsules(g: HandGrasp, cache: dict | None = None):
    """(segment starts, ends, radii) of the collision primitives of grasp ``g`` (float64)."""
    key = id(g)
    if cache is not None and key in cache and cache[key][0] is g:
        return cache[key][1]
    from bigrasp.grasp.hand_terms import collision_segments, hand_geometry

    geo = _GEOMETRY.get(g.side)
    if geo is None:
        geo = _GEOMETRY[g.side] = hand_geometry(build_hand(g.side), dtype=torch.float64)
    rot = Rotation.from_quat(np.asarray(g.quaternion, float)).as_matrix()
    with torch.no_grad():
        frames = geo.hand.fk(torch.tensor(np.asarray(g.position, float)[None]), torch.tensor(rot[None]),
                             torch.tensor(np.asarray(g.joints, float)[None]))
        p0, p1 = collision_segments(geo, frames)
    out = (p0[0], p1[0], geo.radii)
    if cache is not None:
        cache[key] = (g, out)
    return out


def pairing_grip(combo: list[HandGrasp], rec, cfg: GraspStudyConfig, tree: cKDTree | None = None, *,
                 stop_above: float | None = None, overlap_cache: dict | None = None) -> float:
    """The normal force (object weights) the pooled optimiser contacts of ``combo`` need to hold the
    weight (``wrench_lp.required_grip``); inf where they cannot, where a hand lies deeper than
    ``cfg.select_max_penetration`` in the object or the two hands overlap by more than that. With
    ``stop_above``, a value above it is only a lower bound (``required_grip``)."""
    if not pairing_clear(combo, cfg, overlap_cache):
        return float("inf")
    pts, nrm = pooled_contacts(combo, rec, cfg, tree)
    if len(pts) == 0:
        return float("inf")
    return required_grip(pts, nrm, np.asarray(rec.center, float), mu=cfg.q1.mu, n_edges=cfg.q1.n_edges,
                         stop_above=stop_above)


def pairing_unbalanced(combo: list[HandGrasp], rec, cfg: GraspStudyConfig, tree: cKDTree | None = None) -> float:
    """How much of the weight's wrench the pooled contacts of ``combo`` leave unbalanced with at
    most ``cfg.unbalanced_bound`` weights a contact (``wrench_lp.unbalanced_weight``): the choice's
    order among pairings that cannot hold the weight at all (inf grip)."""
    pts, nrm = pooled_contacts(combo, rec, cfg, tree)
    return unbalanced_weight(pts, nrm, np.asarray(rec.center, float), bound=cfg.unbalanced_bound, mu=cfg.q1.mu,
                             n_edges=cfg.q1.n_edges)


def pooled_contacts(combo: list[HandGrasp], rec, cfg: GraspStudyConfig, tree: cKDTree | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The contact points (k, 3) of every hand of ``combo`` and their inward normals (the hand's
    own, else the record's nearest sample's), less the drawn-off ones with
    ``cfg.drawn_off_excluded``: what the grip LPs read."""
    pts, nrm = [], []
    for g in combo:
        p = np.asarray(g.contact_points if g.contact_points is not None else np.zeros((0, 3)), float).reshape(-1, 3)
        n = None if g.contact_normals is None else np.asarray(g.contact_normals, float).reshape(-1, 3)
        if n is None or len(n) != len(p):        # the inward normal of the record's nearest sample
            tree = tree or cKDTree(np.asarray(rec.points, float))
            n = -np.asarray(rec.normals, float)[tree.query(p)[1]] if len(p) else np.zeros((0, 3))
        if cfg.drawn_off_excluded:
            keep = ~drawn_off(g, cfg.drawn_off_below, len(p))
            p, n = p[keep], n[keep]
        pts.append(p), nrm.append(n)
    return np.concatenate(pts).reshape(-1, 3), np.concatenate(nrm).reshape(-1, 3)


def drawn_off(g: HandGrasp, below: float, n: int | None = None) -> np.ndarray:
    """(k,) bool: the contacts of ``g`` that its finger's closing draws off the object
    (``contact_push`` below ``below``); none where that is unknown (or its length is not ``n``)."""
    k = n if n is not None else (0 if g.contact_points is None else len(g.contact_points))
    push = None if g.contact_push is None else np.asarray(g.contact_push, float).reshape(-1)
    if push is None or len(push) != k:
        return np.zeros(k, bool)
    return np.nan_to_num(push, nan=1.0) < below


def _grip_key(combo, grip: float, clear: bool = True, unbalanced: float = 0.0) -> tuple:
    """``ranked_pairings``' key of a pairing by grip: smaller grip, then a pairing ``clear`` of the
    object and of itself (``pairing_clear``), then (among those that cannot hold, inf grip) less of
    the weight left ``unbalanced`` (``pairing_unbalanced``), then more wrap-family hands, then lower
    energy first (the largest key is the best)."""
    # the families' energies weigh different terms: among equal grips (all inf, say) the
    # wrap family's candidates come first, ranked by energy within it; a pairing that would start
    # inside the object or with the hands in each other comes after every one that would not
    return (-grip, bool(clear), -unbalanced, sum(g.family == "wrap" for g in combo), -sum(g.energy for g in combo))


def _unbalanced_key(combo, grip: float, clear: bool, rec, cfg: GraspStudyConfig, tree) -> float:
    """The ``unbalanced`` part of ``_grip_key``: ``pairing_unbalanced`` for a clear pairing that
    cannot hold (with ``cfg.rank_unholdable``), else 0."""
    if np.isfinite(grip) or not clear or not cfg.rank_unholdable:
        return 0.0
    return pairing_unbalanced(list(combo), rec, cfg, tree)


def pairing_clear(combo: list[HandGrasp], cfg: GraspStudyConfig, overlap_cache: dict | None = None) -> bool:
    """Whether no hand of ``combo`` lies deeper than ``cfg.select_max_penetration`` in the object
    (NaN, unknown, passes) and the hands do not overlap each other by more than that."""
    if any(g.penetration > cfg.select_max_penetration for g in combo):    # NaN (unknown) passes
        return False
    return hands_overlap(combo, overlap_cache) <= cfg.select_max_penetration


def choice_tiers(per_hand: list[list[HandGrasp]], cfg: GraspStudyConfig, rec=None) -> list[list[list[HandGrasp]]]:
    """``per_hand`` split into the tiers every choice among pairings goes through, first tier first:
    with ``cfg.opposed_single``, a single hand's thumb-opposed candidates (``thumb_opposed``), then
    its others; with ``cfg.force_closure_single`` (and ``rec``), each of those split again, the
    candidates in force closure (``in_force_closure``) before the rest, opposed or not (with
    ``cfg.force_closure_within_opposed``: the opposed ones first, in force closure or not); two hands,
    or a single split, one tier of all. Empty tiers are dropped. The first choice, the pairs seated
    in its place (``seat_chosen``) and the checked methods' order of trials all follow it."""
    if len(per_hand) != 1:
        return [per_hand]
    cands = per_hand[0]
    opposed = [bool(thumb_opposed(g)) if cfg.opposed_single else True for g in cands]  # None: not opposed
    closure = [True] * len(cands)
    if cfg.force_closure_single and rec is not None:
        tree = cKDTree(np.asarray(rec.points, float))
        closure = [in_force_closure(g, rec, cfg, tree) for g in cands]
    order = [(True, True), (True, False), (False, True), (False, False)]      # (closure, opposed)
    if cfg.force_closure_within_opposed:
        order = [(True, True), (False, True), (True, False), (False, False)]
    tiers = [[g for g, c, o in zip(cands, closure, opposed) if (c, o) == key] for key in order]
    tiers = [[t] for t in tiers if t]
    return tiers if len(tiers) > 1 else [per_hand]


def in_force_closure(g: HandGrasp, rec, cfg: GraspStudyConfig, tree: cKDTree | None = None) -> bool:
    """Whether one hand's seated contacts are in force closure as ``cfg.force_closure_single`` asks:
    Q1 > 0 over them (``agreement.grasp_q1``) and a grip of at most ``cfg.force_closure_grip``
    object weights a contact (``pairing_grip``; None: no bound, the hand only clear of the object
    by ``pairing_clear``, as the grip LP also asks)."""
    tree = tree or cKDTree(np.asarray(rec.points, float))
    pts = np.asarray(g.contact_points if g.contact_points is not None else np.zeros((0, 3)), float).reshape(-1, 3)
    if len(pts) < 2 or grasp_q1({g.side: pts}, rec, cfg.q1, tree, cfg.q1_contacts_per_hand) <= 0.0:
        return False
    bound = cfg.force_closure_grip
    if bound is None:                  # no bound on the grip: clear of the object, as the grip LP asks
        return pairing_clear([g], cfg)
    return pairing_grip([g], rec, cfg, tree, stop_above=bound) <= bound


def ranked_pairings(per_hand: list[list[HandGrasp]], rec, cfg: GraspStudyConfig) -> list[list[HandGrasp]]:
    """Every combination of one candidate per hand, tier by tier (``choice_tiers``), best first
    within a tier by ``cfg.select_by``: the smallest required grip (``pairing_grip``; ties, e.g. all
    inf, to the pairing with more wrap-family hands, then to the lowest energy), or the largest
    pooled Q1 of the optimiser's contacts (ties to the lowest energy), then to the optimiser's order."""
    return [combo for tier in choice_tiers(per_hand, cfg, rec) for combo in _ranked_in_tier(tier, rec, cfg)]


def _ranked_in_tier(per_hand: list[list[HandGrasp]], rec, cfg: GraspStudyConfig) -> list[list[HandGrasp]]:
    """``ranked_pairings`` within one tier."""
    tree = cKDTree(np.asarray(rec.points, float))
    keyed, overlaps = [], {}
    for combo in itertools.product(*per_hand):
        energy = -sum(g.energy for g in combo)
        if cfg.select_by == "grip":
            grip = pairing_grip(list(combo), rec, cfg, tree, overlap_cache=overlaps)
            clear = bool(np.isfinite(grip) or pairing_clear(list(combo), cfg, overlaps))
            key = _grip_key(combo, grip, clear, _unbalanced_key(combo, grip, clear, rec, cfg, tree))
        elif cfg.select_by == "q1":
            contacts = {g.side: np.asarray(g.contact_points if g.contact_points is not None else np.zeros((0, 3)))
                        for g in combo}
            key = (grasp_q1(contacts, rec, cfg.q1, tree, cfg.q1_contacts_per_hand), energy)
        else:
            key = (energy,)
        keyed.append((key, list(combo)))
    keyed.sort(key=lambda kc: kc[0], reverse=True)   # stable: equal keys keep the product order
    return [combo for _, combo in keyed]


def _least_grip_pairing(per_hand: list[list[HandGrasp]], rec, cfg: GraspStudyConfig
                        ) -> tuple[list[HandGrasp], float]:
    """The first of ``ranked_pairings`` by grip and its grip, without the linear programs of the pairings that
    cannot be it: every pairing's vertical load first (a lower bound of its grip), then, in the
    order of those bounds, the full grip of each whose bound does not exceed the least grip found
    so far (its remaining loads stop once they exceed it). A pairing left out needs strictly more
    grip than the chosen one, so the choice, ties included, is ``ranked_pairings``' first."""
    tree = cKDTree(np.asarray(rec.points, float))
    combos = [list(c) for c in itertools.product(*per_hand)]
    overlaps: dict = {}
    # stop_above=-1: the first load alone, the vertical weight
    vertical = [pairing_grip(c, rec, cfg, tree, stop_above=-1.0, overlap_cache=overlaps) for c in combos]
    best, done = float("inf"), []
    for i in sorted(range(len(combos)), key=lambda i: vertical[i]):
        if vertical[i] > best:
            break                      # this one and every later one need more than ``best``
        grip = vertical[i] if not np.isfinite(vertical[i]) else pairing_grip(
            combos[i], rec, cfg, tree, stop_above=best, overlap_cache=overlaps)
        best = min(best, grip)
        done.append((i, grip))
    # the largest key, the earliest pairing among equal keys (the stable sort's first); a finite
    # grip implies a clear pairing (``pairing_grip``), so only the infinite ones are tested, and
    # their unbalanced weight is needed only where no pairing can hold (a finite grip wins)
    def key(ig):
        i, grip = ig
        clear = bool(np.isfinite(grip) or pairing_clear(combos[i], cfg, overlaps))
        unbalanced = _unbalanced_key(combos[i], grip, clear, rec, cfg, tree) if not np.isfinite(best) else 0.0
        return _grip_key(combos[i], grip, clear, unbalanced), -i
    i, grip = max(done, key=key)
    return combos[i], grip


def select_grasps(per_hand: list[list[HandGrasp]], rec, cfg: GraspStudyConfig) -> list[HandGrasp]:
    """One grasp per hand from each hand's best-first optimiser candidates: the first of
    ``ranked_pairings`` (in the first of ``choice_tiers``, by grip, found without ranking them all:
    ``_least_grip_pairing``).
    ContactGrasp likewise ranks its optimised grasps by an analytic quality."""
    per_hand = choice_tiers(per_hand, cfg, rec)[0]
    if cfg.select_by == "grip":
        if cfg.prefer_opposed:
            opposed = [[g for g in c if thumb_opposed(g)] for c in per_hand]
            if all(opposed):
                combo, grip = _least_grip_pairing(opposed, rec, cfg)
                if np.isfinite(grip):
                    return combo
        return _least_grip_pairing(per_hand, rec, cfg)[0]
    return ranked_pairings(per_hand, rec, cfg)[0]


def seat_depth(info: dict) -> float:
    """The deepest overlap (m) a hand of ``seat_grasps``' info was left at (object, ground, hands)."""
    return max((v["depth_mm"] for v in info.values()), default=0.0) / 1000.0


def seat_chosen(rec, grasps: list[HandGrasp], per_hand: list[list[HandGrasp]] | None, urdfs: dict,
                cfg: GraspStudyConfig, mass: float | None) -> tuple[list[HandGrasp], dict, int]:
    """The chosen ``grasps`` seated as a pair (``seat_grasps``) for the lift test. Where the pair
    seats deeper than the lift test starts (``lift.max_start_penetration``; the hands' URDF shapes
    in each other, say, which the choice's capsules did not show), the next pairings of
    ``per_hand`` in the choice's order (``ranked_pairings``) are seated instead, up to
    ``cfg.pair_seat_tries`` in all, and the first that seats clear is taken; none clear: the
    chosen one. Returns the seated grasps, their seating info and the rank taken (0 = the choice)."""
    seated, info = seat_grasps(rec.mesh_path, grasps, urdfs, cfg.lift, mass=mass, cfg=cfg.seat)
    limit = cfg.lift.max_start_penetration
    if per_hand is None or cfg.pair_seat_tries <= 1 or seat_depth(info) <= limit:
        return seated, info, 0
    chosen = [id(g) for g in grasps]
    ranked = [c for c in ranked_pairings(per_hand, rec, cfg) if [id(g) for g in c] != chosen]
    for rank, combo in enumerate(ranked[: cfg.pair_seat_tries - 1], start=1):
        s, i = seat_grasps(rec.mesh_path, combo, urdfs, cfg.lift, mass=mass, cfg=cfg.seat)
        if seat_depth(i) <= limit:
            return s, i, rank
    return seated, info, 0


def _seat_fields(info: dict) -> dict:
    """The trial row's summary of ``seat_grasps``: the largest back-off (mm) and the chains touching."""
    if not info:
        return {}
    return {"seat_back_mm": max(v["back_mm"] for v in info.values()),
            "seat_chains_touching": sum(v["chains_touching"] for v in info.values())}


def jittered(grasps: list[HandGrasp], rng: np.random.Generator, std: float) -> list[HandGrasp]:
    """The grasps with every hand's position moved by an isotropic Gaussian of ``std`` (m)."""
    return [replace(g, position=np.asarray(g.position, float) + rng.normal(0.0, std, 3)) for g in grasps]


def checked_config(cfg: GraspStudyConfig) -> GraspStudyConfig:
    """``cfg`` with the optimiser seeded as the checked methods seed it (``VerifyConfig``): a share
    of the seeds from above. Unchecked, Q1 cannot pick those poses well (38/80 lifts against 46/80
    on the test objects); checked, the more varied candidates give the check more to find."""
    v = cfg.verify
    return replace(cfg, opt=replace(cfg.opt, init_top_fraction=v.init_top_fraction,
                                    top_k_from_above=v.top_k_from_above))


def verified_selection(mesh_path, pairings: list[list[HandGrasp]], urdfs: dict, cfg: GraspStudyConfig,
                       mass: float, grips: dict) -> tuple[list[HandGrasp], dict]:
    """The first of ``pairings`` (best first) that passes ``cfg.verify.lifts`` perturbed lift tests
    (``VerifyConfig``); with ``verify.compare`` > 1, the one of the first ``compare`` to pass whose
    largest tilt over its lifts is smallest. If none passes within ``max_pairings``, the one that
    passed most (the earliest among equals). Returns it and {"verify_tried", "verify_passed",
    "verify_rank"}."""
    v = cfg.verify
    if mass is None:   # no known mass (a user's mesh): the simulator's uniform density, as in the study's lift
        mass = prepare_object(mesh_path, cfg.lift.object).mass
    lift = replace(cfg.lift, push_test=False,          # the check reads the verdict alone
                   stop_when_dropped=cfg.lift.stop_when_dropped or v.stop_when_dropped,
                   max_tilt_deg=cfg.lift.max_tilt_deg if v.max_tilt_deg is None else v.max_tilt_deg)
    def seat(grasps):
        return seat_grasps(mesh_path, grasps, urdfs, cfg.lift, mass=mass, cfg=cfg.seat)[0]

    best, best_ok, best_rank, tried = pairings[0], -1, 0, 0
    passed: list[tuple[float, int, list[HandGrasp]]] = []
    for rank, combo in enumerate(pairings[: v.max_pairings]):
        rng = np.random.default_rng([cfg.seed, 2, rank])
        ok, tilt = 0, 0.0
        for _ in range(v.lifts):     # each perturbed pose seated as the synthesis seats its poses
            res = lift_test(mesh_path, seat(jittered(combo, rng, v.jitter_m)), urdfs, lift,
                            mass=mass * v.mass_factor, grips=grips)
            if not res.success:
                break
            ok, tilt = ok + 1, max(tilt, res.tilt_deg)
        tried += 1
        if ok > best_ok:
            best, best_ok, best_rank = combo, ok, rank
        if ok == v.lifts:
            passed.append((tilt, rank, combo))
            if len(passed) >= v.compare:
                break
    if passed:
        _, best_rank, best = min(passed, key=lambda t: t[:2])
    return seat(best), {"verify_tried": tried, "verify_passed": bool(passed), "verify_rank": best_rank}


def _pinch_round(rec, left, right, per_hand, grasps, verify: dict, urdfs, cfg: GraspStudyConfig, mass,
                 grips) -> tuple[list[HandGrasp], dict]:
    """The check again over the pinch family (``VerifyConfig.pinch``): the pairing it chooses
    (``verified_selection``) replaces ``grasps`` if one passes; ``verify`` counts the tries of
    both rounds and records ``verify_pinch``."""
    sides = ([("left", left)] if left is not None else []) + [("right", right)]
    pinch = pinch_hands(sides, rec.points, rec.normals, optimiser_surface(rec, cfg), cfg.opt,   # pinch_opt seeds
                        cfg.verify.pinch_faces, np.asarray(rec.center, float))                   # from above itself
    verify = {**verify, "verify_pinch": False}
    if all(p is None for p in pinch):
        return grasps, verify
    hands = [p if p is not None else c for p, c in zip(pinch, per_hand)]
    return _next_round(rec, hands, grasps, verify, urdfs, cfg, mass, grips, verify_pinch=True)


def _next_round(rec, per_hand, grasps, verify: dict, urdfs, cfg: GraspStudyConfig, mass, grips, **mark
                ) -> tuple[list[HandGrasp], dict]:
    """One more round of the check, over the pairings of ``per_hand``, after earlier rounds that
    ``verify`` counts: the pairing it chooses (with ``mark`` added to ``verify``) if one passes,
    else ``grasps``; the tries of every round counted, the rank among all of them."""
    found, v = verified_selection(rec.mesh_path, ranked_pairings(per_hand, rec, cfg), urdfs, cfg, mass, grips)
    tried = verify["verify_tried"] + v["verify_tried"]
    if not v["verify_passed"]:
        return grasps, {**verify, "verify_tried": tried}
    return found, {**verify, "verify_tried": tried, "verify_passed": True, **mark,
                   "verify_rank": verify["verify_tried"] + v["verify_rank"]}


def _retry_round(rec, left, right, grasps, verify: dict, urdfs, cfg: GraspStudyConfig, k: int, mass,
                 grips) -> tuple[list[HandGrasp], dict]:
    """The check again over fresh candidates (``VerifyConfig.retries``): each hand optimised as in
    the first round (``cfg`` is the checked config) from the seeds of ``opt.seed + k``, then, if none
    of those passes and ``verify.pinch`` is on, the pinch family from the same seeds. The pairing it
    chooses replaces ``grasps`` if one passes; ``verify`` counts the tries and records ``verify_retry``."""
    fresh = replace(cfg, opt=replace(cfg.opt, seed=cfg.opt.seed + k))
    per_hand = synthesise(rec, left, right, fresh)[3]
    grasps, verify = _next_round(rec, per_hand, grasps, verify, urdfs, cfg, mass, grips, verify_retry=k)
    if verify["verify_passed"] or not cfg.verify.pinch:
        return grasps, verify
    grasps, verify = _pinch_round(rec, left, right, per_hand, grasps, verify, urdfs, fresh, mass, grips)
    return grasps, ({**verify, "verify_retry": k} if verify["verify_passed"] else verify)


# --- scoring ---------------------------------------------------------------------------------

def _opt_contacts(grasps: list[HandGrasp], targets: dict) -> dict[str, np.ndarray]:
    """Each hand's optimiser contact points, or its targets when it touches nothing."""
    out = {}
    for g in grasps:
        c = g.contact_points
        out[g.side] = np.asarray(c, float).reshape(-1, 3) if c is not None and len(c) else targets[g.side]
    return out


# --- one trial -------------------------------------------------------------------------------

def _grasp_json(grasps: list[HandGrasp], targets: dict, terms: dict, energy: float,
                cfg: GraspStudyConfig) -> dict:
    hands = {g.side: {"position": np.asarray(g.position).tolist(),
                      "quaternion_xyzw": np.asarray(g.quaternion).tolist(),
                      "joint_names": hand_joint_names(g.side), "joints": np.asarray(g.joints).tolist(),
                      "energy": float(g.energy), "family": g.family,
                      "targets": np.asarray(targets[g.side]).tolist(),
                      "contact_points": np.asarray(g.contact_points if g.contact_points is not None else
                                                   np.zeros((0, 3))).tolist()} for g in grasps}
    return {"mode": cfg.mode if len(grasps) > 1 else "single", "hands": hands, "energy": float(energy),
            "terms": {k: float(v) for k, v in terms.items()}}


def strict_json(value):
    """``value`` with every NaN or infinite float (and numpy scalar) made JSON-safe: non-finite -> None,
    so that strict readers (JavaScript, jq) accept the files (an unlabelled mesh's agreement is NaN)."""
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict_json(value.tolist())
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def _write_json(path: Path, data: dict) -> Path:
    path.write_text(json.dumps(strict_json(data), indent=1, default=float, allow_nan=False))
    return path


def grasp_trial(rec, method: str, targets_left, targets_right, cfg: GraspStudyConfig | None = None, *,
                work_dir: str | Path, picture: bool = True, simulate: bool = True) -> dict:
    """Optimise, simulate and score one grasp of ``rec`` (an ``ObjectRecord`` or anything with its
    fields ``id, category, points, normals, labels, center, scale, mesh_path``).

    ``targets_left`` None means one right hand. Writes ``grasp.json``, ``sim.json`` and (with
    ``picture``) ``grasp.png`` and ``sim.png`` into ``work_dir``; returns a flat row. Without
    ``simulate`` no lift test runs: no ``sim.*`` files, and the row has only the optimiser's scores."""
    cfg = cfg or GraspStudyConfig()
    if simulate and not Path(rec.mesh_path).is_file():        # before the optimisation, not after it
        raise InputError(rec.mesh_path, f"mesh file of {rec.id!r} not found: the lift test needs it")
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(cfg.seed)

    right = trial_targets(targets_right, rec, cfg, rng)
    left = None if targets_left is None else trial_targets(targets_left, rec, cfg, rng)
    targets = {"right": right} if left is None else {"left": left, "right": right}
    t0, c0 = time.perf_counter(), time.process_time()
    checked = is_checked(method)
    if checked and (not simulate or (left is not None and cfg.mode == "joint")):
        raise InputError("method", f"{method!r} chooses its grasp by simulated lifts among each hand's "
                                   "candidates: it needs the lift test and grasp.mode=separate")
    opt_cfg = checked_config(cfg) if checked else cfg
    seat = None
    if simulate:
        mass, mass_source = record_mass(rec, cfg)
        urdfs = hand_urdfs(cfg.hand_cache_dir or work.parent / "_hands")
        seat = None if checked else candidate_seating(rec.mesh_path, urdfs, cfg, mass=mass)
    grasps, energy, terms, per_hand = synthesise(rec, left, right, opt_cfg, seat)
    opt_s, opt_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    if simulate:
        grips = {g.side: grip_limits(build_hand(g.side), cfg.lift.fingertip_force, cfg.lift.abduction_share)
                 for g in grasps}
    verify, seated, pair_rank = {}, {}, None
    if simulate and not checked:   # the checked methods seat every pairing they try (verified_selection)
        grasps, seated, pair_rank = seat_chosen(rec, grasps, per_hand, urdfs, cfg, mass)
        if pair_rank:
            energy, terms = sum(g.energy for g in grasps), {f"{g.side}/total": g.energy for g in grasps}
    if checked and per_hand is not None:       # checked implies simulate (raised above otherwise)
        t1 = time.perf_counter()
        grasps, verify = verified_selection(rec.mesh_path, ranked_pairings(per_hand, rec, cfg), urdfs, cfg,
                                            mass, grips)
        if not verify["verify_passed"] and cfg.verify.pinch:
            grasps, verify = _pinch_round(rec, left, right, per_hand, grasps, verify, urdfs, cfg, mass, grips)
        for k in range(cfg.verify.retries if not verify["verify_passed"] else 0):
            grasps, verify = _retry_round(rec, left, right, grasps, verify, urdfs, opt_cfg, k + 1, mass, grips)
            if verify["verify_passed"]:
                break
        if not verify["verify_passed"] and cfg.verify.fallback == "unchecked":
            grasps = synthesise(rec, left, right, cfg)[0]          # the unchecked method's own choice
            verify["verify_fallback"] = "unchecked"
            grasps, seated = seat_grasps(rec.mesh_path, grasps, urdfs, cfg.lift, mass=mass, cfg=cfg.seat)
        verify["verify_s"] = time.perf_counter() - t1
        energy = sum(g.energy for g in grasps)
        terms = {f"{g.side}/total": g.energy for g in grasps}
    _write_json(work / "grasp.json", {**_grasp_json(grasps, targets, terms, energy, cfg),
                                      # poses seated on the collision shape (bigrasp.sim.placement); the
                                      # contact points and energies are the optimiser's, before the seating
                                      "seated": bool(simulate and cfg.seat.enabled), "seat": seated})
    if picture:
        save_grasp_views(work, rec, grasps, targets, f"{rec.id} {method}")
    if not simulate:
        return _optimiser_row(rec, method, grasps, targets, cfg, opt_s, opt_cpu_s, energy)
    res = lift_test(rec.mesh_path, grasps, urdfs, cfg.lift, mass=mass, grips=grips,
                    render_path=work / "sim.png" if picture else None)
    evidence = {}
    if cfg.lift_repeats:
        reps = repeat_lifts(rec.mesh_path, grasps, urdfs, cfg.lift, mass=mass, grips=grips, n=cfg.lift_repeats,
                            max_shift=cfg.lift_jitter_m, max_turn_deg=cfg.lift_jitter_deg, seed=[cfg.seed, 1],
                            seat=lambda g: seat_grasps(rec.mesh_path, g, urdfs, cfg.lift, mass=mass, cfg=cfg.seat)[0])
        evidence.update(repeat_fields(res, reps))
    if cfg.cross_sim:
        evidence.update(cross_sim_lift(rec.mesh_path, grasps, cfg.lift, mass=mass, single=res))
    return _score(rec, method, grasps, targets, res, cfg, work,
                  {"opt_s": opt_s, "opt_cpu_s": opt_cpu_s, "energy": energy, "mass": mass, "mass_source": mass_source,
                   **evidence, **verify, **_seat_fields(seated), **_candidate_fields(per_hand),
                   **({} if pair_rank is None else {"seat_pair_rank": pair_rank})})


def save_grasp_views(work: Path, rec, grasps: list[HandGrasp], targets: dict, title: str) -> None:
    """``grasp.png`` (the posed hands shaded on the object, two views) and ``scene.glb`` (the same
    scene for a glTF viewer, in the mesh's frame, metres); without a mesh file, the point picture."""
    mesh = optimiser_mesh(rec)
    if mesh is None:
        from bigrasp.hands.picture import save_grasp_picture
        save_grasp_picture(work / "grasp.png", rec.points, grasps, list(targets.values()), title)
        return
    from bigrasp.hands.scene import save_grasp_render, save_scene_glb
    save_grasp_render(work / "grasp.png", mesh, grasps, targets, title)
    save_scene_glb(work / "scene.glb", mesh, grasps, targets)


def _optimiser_row(rec, method, grasps, targets, cfg: GraspStudyConfig, opt_s, opt_cpu_s, energy,
                   tree: cKDTree | None = None) -> dict:
    """The scores every trial has, simulated or not: the optimiser's Q1, agreement, time, energy."""
    pts = np.asarray(rec.points, float)
    opt_c = _opt_contacts(grasps, targets)
    labels = getattr(rec, "labels", None)
    agreement = (annotation_agreement(opt_c, pts, labels, single=len(grasps) == 1)
                 if labels is not None else float("nan"))
    tree = cKDTree(pts) if tree is None else tree
    return {"object": rec.id, "category": rec.category, "method": method,
            "mode": cfg.mode if len(grasps) > 1 else "single",
            "q1_opt": grasp_q1(opt_c, rec, cfg.q1, tree, cfg.q1_contacts_per_hand),
            # the selection metric: object weights of normal force the optimiser's contacts need (inf: cannot hold)
            "grip_required": pairing_grip(list(grasps), rec, cfg),
            "agreement": float(agreement), "opt_s": float(opt_s), "opt_cpu_s": float(opt_cpu_s),
            "energy": float(energy)}


def _candidate_fields(per_hand: list[list[HandGrasp]] | None) -> dict:
    """The trial row's count of the candidates the choice was among, of those with the thumb
    opposed (``thumb_opposed``; on seated candidates), over both hands, and of the optimiser
    batches they came from (``batches``: 1, plus each fresh batch of ``opposed_retries`` or
    ``grip_retries``; one seed a batch)."""
    if per_hand is None:
        return {}
    every = [g for c in per_hand for g in c]
    return {"candidates": len(every), "candidates_opposed": sum(bool(thumb_opposed(g)) for g in every),
            "batches": len({g.seed for g in every})}


def _all_opposed(grasps: list[HandGrasp]) -> bool | None:
    """Whether every hand's thumb opposes another of its parts (``sim.placement.thumb_opposed``, on
    the contacts the choice saw); None where a hand's contact links are unknown."""
    each = [thumb_opposed(g) for g in grasps]
    return None if any(v is None for v in each) else all(each)


def _score(rec, method, grasps, targets, res, cfg: GraspStudyConfig, work: Path, extra: dict) -> dict:
    """The optimiser's row plus the lift test's outcome and the Q1 of the simulated contacts."""
    pts = np.asarray(rec.points, float)
    tree = cKDTree(pts)
    base = _optimiser_row(rec, method, grasps, targets, cfg, extra["opt_s"], extra["opt_cpu_s"],
                          extra["energy"], tree)
    sim_c = {s: sim_contacts_in_mesh_frame(c, res.lift_height, res.z_shift, tree, pts)
             for s, c in res.contact_points.items()}
    has_sim = any(len(c) for c in sim_c.values())
    q1 = (grasp_q1(sim_c, rec, cfg.q1, tree, cfg.q1_contacts_per_hand) if has_sim else base["q1_opt"])
    hold_n = target_hold_force(list(targets.values()), pts, rec.normals, rec.center, float(res.object_mass),
                               mu=cfg.q1.mu, n_edges=cfg.q1.n_edges, tree=tree)
    n = res.n_contacts
    mm = lambda v: None if v is None else 1000.0 * float(v)   # noqa: E731
    row = {**{k: base[k] for k in ("object", "category", "method", "mode")}, "success": bool(res.success),
           "outcome": res.outcome, "push_ok": res.push_ok,
           "lift_height": float(res.lift_height), "tilt_deg": float(res.tilt_deg), "yaw_deg": float(res.yaw_deg),
           "dropped": bool(res.dropped), "start_penetration_mm": mm(res.start_penetration),
           "start_ground_penetration_mm": mm(res.start_ground_penetration),
           "start_hand_penetration_mm": mm(res.start_hand_penetration),
           "grip_peak_over_weight": res.grip_peak_over_weight, "grip_hold_over_weight": res.grip_hold_over_weight,
           "release_slip_mm": mm(res.release_slip), "release_turn_deg": res.release_turn_deg,
           "press_over_weight": res.press_over_weight, "held_support_over_weight": res.held_support_over_weight,
           "joints_at_limit": int(res.joints_at_limit),
           "q1": q1, "q1_source": "sim" if has_sim else "optimiser",
           **{k: base[k] for k in ("q1_opt", "grip_required", "agreement", "opt_s", "opt_cpu_s")},
           "target_hold_N": hold_n, "target_holdable": holdable(hold_n, cfg.lift.fingertip_force),
           "thumb_opposed": _all_opposed(grasps),
           "contacts_drawn_off": (None if any(g.contact_push is None for g in grasps) else
                                  int(sum(drawn_off(g, cfg.drawn_off_below).sum() for g in grasps))),
           "sim_s": float(res.timings["total_s"]),
           "n_contacts_left": int(n.get("left", 0)), "n_contacts_right": int(n.get("right", 0)),
           "energy": base["energy"], "mass": float(res.object_mass), "mass_source": extra["mass_source"],
           **{k: extra.get(k) for k in EVIDENCE_FIELDS},       # None without lift_repeats / cross_sim
           **{k: v for k, v in extra.items() if k.startswith(("verify_", "seat_", "candidates", "batches"))}}
    _write_json(work / "sim.json", {**res.to_dict(), "trial": row})
    return row


# --- summaries -------------------------------------------------------------------------------

def summarise_trials(rows: list[dict]) -> pd.DataFrame:
    """Per method x category: success rate, mean Q1, mean agreement (NaN-skipping) and the count;
    with jittered repeats (``lift_repeats``), also the mean ``lift_rate``."""
    if not rows:
        raise InputError("trials", "no trial rows")
    frame = pd.DataFrame(rows)
    frame["success"] = frame["success"].astype(float)
    cols = {"success_rate": ("success", "mean"), "q1": ("q1", "mean"), "agreement": ("agreement", "mean")}
    if "lift_rate" in frame and frame["lift_rate"].notna().any():
        cols["lift_rate"] = ("lift_rate", "mean")
    out = frame.groupby(["method", "category"], sort=False).agg(**cols, n=("success", "size"))
    return out.reset_index()


def table1(rows: list[dict]):
    """The paper's Table 1 (rows "single-handed" and "ours") from trial rows of methods single/ours."""
    from bigrasp.reporting.tables import success_table
    picked = [{"method": TABLE1_NAMES[r["method"]], "category": r["category"], "success": bool(r["success"])}
              for r in rows if r["method"] in TABLE1_NAMES]
    if not picked:
        raise InputError("trials", "no 'single' or 'ours' trial rows for Table 1")
    return success_table(picked)
