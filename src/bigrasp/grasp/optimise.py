"""ContactGrasp-style grasp optimisation (paper Sec. 3.5; Brahmbhatt et al. 2019) in torch.

Adam runs on (base translation, base rotation as 6-D, joints) for ``n_init`` seeds at once; then,
as GraspIt!'s autograsp closes the hand ContactGrasp starts from, ``close_steps`` joint-only steps
add the closing term (fingers curl until the penetration term stops them on the object). The
result is ranked by the final total energy without the closing term (which contains the contact
agreement, the attraction term), recomputed after clipping the joints to their limits.

Both are off by default here and on in the grasp study (``bigrasp.grasp.study._study_opt``, with
the measurements).
``optimise_hand`` treats one hand alone, as the paper does; ``optimise_hands_candidates`` does the
same for both hands at once; ``optimise_bimanual`` optimises both hands together with inter-hand
penetration, balance and opposition terms (see ``energy``). The two-hand functions run both hands
as one stacked batch of the right hand's geometry (``_both_terms``): the loop's cost is mostly
per-operation overhead, so this costs about 0.7 of two separate passes.
"""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import replace

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from bigrasp.grasp import energy as E
from bigrasp.grasp.autograsp import close_fingers
from bigrasp.grasp.geometry import NearestSearch, nearest_index, signed_distance
from bigrasp.grasp.hand_terms import hand_terms, inter_hand_penetration, stacked_hand_terms
from bigrasp.grasp.init import bar_seed_count, initial_poses, top_seed_count
from bigrasp.grasp.langevin import MetropolisWalk
from bigrasp.grasp.problem import GraspOptConfig, HandProblem, ObjectSurface, hand_problem, object_surface
from bigrasp.grasp.types import HandGrasp
from bigrasp.hands.kinematics import rotation_6d_to_matrix

# The left hand is the right one reflected by diag(1, -1, 1) in the palm frame (hands/model.py), so
# its link frames are F_left = F(base_rot @ M) @ M4, with F the right hand's FK: both hands can run
# as one stacked batch of the right hand's geometry (``_both_terms``).
_MIRROR = torch.diag(torch.tensor([1.0, -1.0, 1.0]))
_MIRROR4 = torch.diag(torch.tensor([1.0, -1.0, 1.0, 1.0]))

_TERMS = ("attraction", "repulsion", "penetration", "self_penetration", "joint_limits", "pad_opposition", "palm",
          "pinch", "force_closure", "contact")


class _Pose:
    """Leaf tensors for one hand's B poses."""

    def __init__(self, problem: HandProblem, surface: ObjectSurface, cfg: GraspOptConfig,
                 rng: np.random.Generator) -> None:
        model = problem.geo.hand.model
        pos, rot, q = initial_poses(model, problem.targets, surface.points, surface.normals, surface.com,
                                    cfg.n_init, rng, cfg.init_flex, cfg.init_distance, cfg.init_cone_deg,
                                    cfg.init_top_fraction, cfg.init_bar_fraction, cfg.init_pinch_roll)
        if cfg.init_clear_hull and surface.mesh is not None:
            pos = _clear_of_hull(problem, surface, pos, rot, q, cfg)
        f32 = lambda a: torch.tensor(a, dtype=torch.float32, requires_grad=True)  # noqa: E731
        self.pos = f32(pos)                                                   # (B, 3)
        self.d6 = f32(np.concatenate([rot[:, :, 0], rot[:, :, 1]], axis=1))   # (B, 6)
        self.q = f32(q)                                                       # (B, J)

    def groups(self, cfg: GraspOptConfig, joints_only: bool = False) -> list[dict]:
        joints = [{"params": [self.q], "lr": cfg.lr_joints}]
        if joints_only:
            return joints
        return [{"params": [self.pos], "lr": cfg.lr}, {"params": [self.d6], "lr": cfg.lr_rotation}, *joints]

    def frames(self, problem: HandProblem, joints: torch.Tensor | None = None) -> torch.Tensor:
        q = self.q if joints is None else joints
        return problem.geo.hand.fk(self.pos, rotation_6d_to_matrix(self.d6), q)


def _clear_of_hull(problem: HandProblem, surface: ObjectSurface, pos: np.ndarray, rot: np.ndarray, q: np.ndarray,
                   cfg: GraspOptConfig, step: float = 0.01, max_steps: int = 15) -> np.ndarray:
    """Seed positions (B, 3) moved back along the palm normal, 1 cm at a time (at most 15 cm),
    until no collision sphere overlaps the object's convex hull or the table: every seed starts
    outside the object, as DexGraspNet's start outside the inflated hull. A seed placed with its
    fingers through the object otherwise settles inside it, or inside a mug's cup, where the
    penetration term no longer pushes and the targets are a wall's thickness away."""
    from bigrasp.grasp.hand_terms import collision_segments, penetration_queries

    hull = surface.hull_distance()
    geo, pos = problem.geo, pos.copy()
    back = -rot[:, :, 2]                                   # away from the object: minus the palm normal
    ground = problem.obj.ground_z
    hit = np.zeros(len(pos), dtype=bool)
    moved = np.ones(len(pos), dtype=bool)                  # seeds whose spheres are tested (a seed left
    with torch.no_grad():                                  # where it was keeps its verdict)
        for _ in range(max_steps):
            frames = geo.hand.fk(torch.tensor(pos, dtype=torch.float32), torch.tensor(rot, dtype=torch.float32),
                                 torch.tensor(q, dtype=torch.float32))
            qs, radii = penetration_queries(geo, *collision_segments(geo, frames))
            sub = qs[torch.as_tensor(moved)]
            sd = hull.signed(sub.reshape(-1, 3).double().numpy()).reshape(sub.shape[:2])
            hit[moved] = (sd < radii.numpy()[None]).any(1)
            low = np.zeros_like(hit) if ground is None else (qs[..., 2].numpy() - ground < radii.numpy()[None]).any(1)
            if not (hit | low).any():
                break
            pos[hit] += step * back[hit]
            pos[low, 2] += step                            # through the table: up
            moved = hit | low
    return pos


def _terms(problem: HandProblem, pose: _Pose, cfg: GraspOptConfig, clip: bool = False,
           search: NearestSearch | None = None) -> dict:
    q = pose.q
    if clip:
        q = torch.maximum(torch.minimum(q, problem.geo.hand.upper), problem.geo.hand.lower)
    frames = pose.frames(problem, q)
    out = hand_terms(problem.geo, frames, q, problem.targets_t, problem.obj, cfg.weights.pad,
                     cfg.repulsion_margin, search)
    out["_frames"], out["_q"] = frames, q
    return out


def _both_terms(left: HandProblem, right: HandProblem, pl: _Pose, pr: _Pose, cfg: GraspOptConfig,
                search: NearestSearch | None = None) -> tuple[dict, dict]:
    """``_terms`` of the left and the right hand in one stacked pass (same values, tested): the
    left poses run through the right hand's FK with a reflected base rotation, and their true
    frames are recovered as F @ M4 for everything downstream (``_to_grasp``, palm pose)."""
    hand = right.geo.hand
    rot = torch.cat([rotation_6d_to_matrix(pl.d6) @ _MIRROR, rotation_6d_to_matrix(pr.d6)])
    q = torch.cat([pl.q, pr.q])
    frames = hand.fk(torch.cat([pl.pos, pr.pos]), rot, q)
    parts = [(left.targets_t, left.obj.non_contact), (right.targets_t, right.obj.non_contact)]
    tl, tr = stacked_hand_terms(right.geo, frames, q, parts, right.obj, cfg.weights.pad,
                                cfg.repulsion_margin, search, key="both")
    B = pl.q.shape[0]
    tl["_frames"], tl["_q"] = frames[:B] @ _MIRROR4, pl.q
    tr["_frames"], tr["_q"] = frames[B:], pr.q
    return tl, tr


def _weighted(terms: dict, cfg: GraspOptConfig, closing: bool = False) -> torch.Tensor:
    """The ranked energy; with ``closing``, plus the closing phase's ``weights.closing`` term."""
    w = cfg.weights
    total = sum(getattr(w, name) * terms[name] for name in _TERMS)
    return total + w.closing * terms["closing"] if closing else total


@contextmanager
def _threads(n: int):
    """Small tensors run fastest on one thread; oversubscribed cores make torch's pool spin."""
    before = torch.get_num_threads()
    torch.set_num_threads(max(1, n))
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _run_adam(pose_list: list[_Pose], loss_fn, cfg: GraspOptConfig, joints_only: bool = False,
              steps: int | None = None) -> None:
    """``loss_fn(search)`` -> (B,) energy; Adam on every pose's leaves for ``steps`` (default
    ``cfg.steps``) steps; with ``joints_only`` the hand bases stay where they are (closing phase).
    With ``cfg.langevin`` on, the main phase is an annealed Langevin search instead: each Adam step
    a proposal with noise, kept or refused per candidate by a Metropolis test (``langevin``)."""
    steps = cfg.steps if steps is None else steps
    if steps <= 0:
        return
    per_pose = [pose.groups(cfg, joints_only) for pose in pose_list]
    groups = [g for gs in per_pose for g in gs]
    walk = None
    if cfg.langevin.enabled and not joints_only:     # the closing phase stays a descent
        walk = MetropolisWalk([g["params"][0] for g in groups], [k for k, gs in enumerate(per_pose) for _ in gs],
                              cfg.langevin, steps, cfg.seed)
    opt = torch.optim.Adam(groups)
    # cosine decay to 10 % damps the end-of-run oscillation of Adam on the hinge terms
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(steps, 1), eta_min=0.0)
    base = [g["lr"] for g in opt.param_groups]
    search = NearestSearch()
    for step in range(steps):
        search.refresh = step % cfg.nn_refresh_every == 0
        opt.zero_grad(set_to_none=True)
        energy = loss_fn(search)
        energy.sum().backward()
        if walk is not None:
            walk.test(step, energy)
        opt.step()
        sched.step()
        for g, lr0 in zip(opt.param_groups, base):
            g["lr"] = max(g["lr"], 0.1 * lr0)
        if walk is not None:
            walk.perturb(step, [g["lr"] for g in opt.param_groups])
    if walk is not None:                             # the last proposal tested too
        search.refresh = True
        with torch.no_grad():
            walk.test(steps, loss_fn(search))


def _to_grasp(problem: HandProblem, terms: dict, b: int, total: float, cfg: GraspOptConfig) -> HandGrasp:
    frames, q = terms["_frames"][b].detach(), terms["_q"][b].detach()
    rot = frames[0, :3, :3].double().numpy()
    cand = terms["_cand"][b:b + 1].detach()                                  # (1, M, 3)
    obj, model = problem.obj, problem.geo.hand.model
    if obj.exact is not None:                 # the mesh's own closest points and normals
        c, sign, nrm = obj.exact.closest(cand[0].double().numpy())
        gap = torch.as_tensor(sign * np.linalg.norm(cand[0].double().numpy() - c, axis=1))
        touching = gap.abs() < cfg.contact_tol
        n, on_surface = torch.as_tensor(nrm), torch.as_tensor(c)
    else:
        idx = nearest_index(cand, obj.points)                                    # (1, M)
        gap = signed_distance(cand, obj.points, obj.normals, obj.table, idx)[0]  # (M,)
        touching = gap.abs() < cfg.contact_tol
        n = obj.normals[idx[0]]
        on_surface = cand[0] - gap[:, None] * n                                  # candidates projected onto the face
    return HandGrasp(side=problem.side, position=frames[0, :3, 3].double().numpy(),
                     quaternion=Rotation.from_matrix(rot).as_quat(),
                     joints=np.clip(q.double().numpy(), model.lower, model.upper),  # float32 rounding
                     energy=float(total), contact_points=on_surface[touching].double().numpy(),
                     contact_normals=-n[touching].double().numpy(),
                     penetration=float(terms["_max_penetration"][b]), seed=int(cfg.seed))


def _summary(terms: dict, total: torch.Tensor, b: int) -> dict[str, float]:
    out = {name: float(terms[name][b]) for name in _TERMS}
    out["max_penetration_m"] = float(terms["_max_penetration"][b])
    out["total"] = float(total[b])
    return out


def optimise_hand_candidates(side: str, targets, obj, cfg: GraspOptConfig | None = None, non_contact=None,
                             com=None) -> tuple[list[HandGrasp], list[dict[str, float]]]:
    """The ``cfg.top_k`` best grasps of one hand for target contact points (K, 3), best first, with
    their per-term energies. ``obj`` is a trimesh mesh (metres) or (points, outward normals)."""
    cfg = cfg or GraspOptConfig()
    with _threads(cfg.threads):
        return _optimise_hand(side, targets, obj, cfg, non_contact, com)


def _optimise_hand(side, targets, obj, cfg: GraspOptConfig, non_contact, com):
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    surface = object_surface(obj, cfg, com)
    problem = hand_problem(side, targets, surface, cfg, non_contact)
    pose = _Pose(problem, surface, cfg, rng)
    _run_adam([pose], lambda search: _weighted(_terms(problem, pose, cfg, search=search), cfg), cfg)
    _run_adam([pose], lambda search: _weighted(_terms(problem, pose, cfg, search=search), cfg, closing=True), cfg,
              joints_only=True, steps=cfg.close_steps)
    return _ranked(problem, pose, cfg)


def _close(problem: HandProblem, pose: _Pose, cfg: GraspOptConfig) -> None:
    """With ``cfg.autograsp`` on and the object's mesh at hand, every finger of every pose closed
    until it touches the mesh (``autograsp.close_fingers``), in place."""
    if not cfg.autograsp.enabled or problem.obj.exact is None:
        return
    with torch.no_grad():
        q = torch.maximum(torch.minimum(pose.q, problem.geo.hand.upper), problem.geo.hand.lower)
        closed = close_fingers(problem.geo, pose.pos, rotation_6d_to_matrix(pose.d6), q, problem.obj.exact,
                               problem.obj.ground_z, cfg.autograsp)
        pose.q.copy_(torch.as_tensor(closed, dtype=pose.q.dtype))


def _ranked(problem: HandProblem, pose: _Pose, cfg: GraspOptConfig):
    """The ``cfg.top_k`` lowest-energy poses (joints clipped to their limits; with ``cfg.autograsp``
    the fingers closed onto the object first) and their terms."""
    _close(problem, pose, cfg)
    with torch.no_grad():
        terms = _terms(problem, pose, cfg, clip=True)
        total = _weighted(terms, cfg)
    order = candidate_order(total, cfg)
    n_bar = bar_seed_count(cfg.init_bar_fraction, cfg.init_top_fraction, int(total.shape[0]))
    grasps = [_to_grasp(problem, terms, b, float(total[b]), cfg) for b in order]
    return ([replace(g, family="bar") if b < n_bar else g for g, b in zip(grasps, order)],
            [_summary(terms, total, b) for b in order])


def candidate_order(total: torch.Tensor, cfg: GraspOptConfig) -> list[int]:
    """Indices of the ``cfg.top_k`` kept seeds, lowest energy first. With seeds from above (the last
    ``init_top_fraction`` of the batch, ``init.initial_poses``) and ``top_k_from_above`` > 0, that
    many are the best of those seeds and the rest the best of the others, so that both pose
    families reach the choice among the candidates whichever has the lower energies; likewise
    ``top_k_bar`` of the seeds across the region's long axis (the first ``init_bar_fraction``)."""
    B = int(total.shape[0])
    n_top = top_seed_count(cfg.init_top_fraction, B)
    n_bar = bar_seed_count(cfg.init_bar_fraction, cfg.init_top_fraction, B)
    k_above = min(cfg.top_k_from_above, n_top, cfg.top_k)
    k_bar = min(cfg.top_k_bar, n_bar, cfg.top_k - k_above)
    if k_above <= 0 and k_bar <= 0:
        return torch.argsort(total)[: cfg.top_k].tolist()
    lo = n_bar if k_bar > 0 else 0          # without bar slots the bar seeds compete with the side ones
    side = lo + torch.argsort(total[lo: B - n_top])[: cfg.top_k - k_above - k_bar]
    above = (B - n_top) + torch.argsort(total[B - n_top:])[:k_above]
    bar = torch.argsort(total[:n_bar])[:k_bar]
    kept = torch.cat([bar, side, above])
    return kept[torch.argsort(total[kept])].tolist()


def optimise_hands_candidates(targets_left, targets_right, obj, cfg: GraspOptConfig | None = None, com=None):
    """Each hand optimised alone, as ``optimise_hand_candidates`` (the paper's separate synthesis),
    but both in one stacked batch: the same poses (same seeds, each hand's own energy, Adam per
    parameter; tested equal) in about 0.7 of the time of two calls. Returns
    ((left grasps, left terms), (right grasps, right terms))."""
    cfg = cfg or GraspOptConfig()
    with _threads(cfg.threads):
        torch.manual_seed(cfg.seed)
        surface = object_surface(obj, cfg, com)
        left = hand_problem("left", targets_left, surface, cfg)
        right = hand_problem("right", targets_right, surface, cfg)
        pl = _Pose(left, surface, cfg, np.random.default_rng(cfg.seed))
        pr = _Pose(right, surface, cfg, np.random.default_rng(cfg.seed))

        def energy(search, closing=False):
            return torch.cat([_weighted(t, cfg, closing) for t in _both_terms(left, right, pl, pr, cfg, search)])

        _run_adam([pl, pr], energy, cfg)
        _run_adam([pl, pr], lambda search: energy(search, closing=True), cfg, joints_only=True,
                  steps=cfg.close_steps)
        return _ranked(left, pl, cfg), _ranked(right, pr, cfg)


# the settings one stacked pass of several candidate families shares (``optimise_hand_families``):
# the loop's (steps, learning rates, nearest-point refreshes, threads), the surface's (samples,
# exact distance, support plane) and the terms' shared arguments; the rest (seeds, initial poses,
# weights, targets, closing phase, kept candidates) may differ between families
_SHARED = ("steps", "lr", "lr_rotation", "lr_joints", "nn_refresh_every", "threads", "seed", "n_surface",
           "exact_distance", "exact_spacing", "exact_band", "support_plane", "capsule_samples",
           "repulsion_margin")


def families_stackable(cfgs: list[GraspOptConfig]) -> bool:
    """Whether ``optimise_hand_families`` can run these families' configs as one stacked pass: the
    ``_SHARED`` settings and the pad weight equal, no Langevin search (its walk draws per batch)."""
    first = cfgs[0]
    return all(getattr(c, f) == getattr(first, f) for c in cfgs for f in _SHARED) and \
        all(c.weights.pad == first.weights.pad and not c.langevin.enabled for c in cfgs)


def optimise_hand_families(side: str, families: list[tuple[np.ndarray, GraspOptConfig]], obj, com=None
                           ) -> list[tuple[list[HandGrasp], list[dict[str, float]]]]:
    """Several candidate families of one hand (``families``: (targets, config) each; the study's
    wrap batch and its pinch family) optimised in one stacked pass of the main phase, each family
    with its own seeds, energy and targets, then each family's own closing phase and ranking. The
    same poses as ``optimise_hand_candidates`` on each family (Adam per parameter, every term per
    pose; tested) at less cost: the loop's cost is mostly per-operation overhead (about 14 ms a step
    plus 0.25 ms a seed on these cores), so the pinch family's 32 seeds ride on the wrap batch's
    steps. Families whose configs cannot share a pass (``families_stackable``) run one by one.
    Returns one (grasps, terms) per family, as ``optimise_hand_candidates``."""
    cfgs = [c for _, c in families]
    if len(families) < 2 or not families_stackable(cfgs):
        return [optimise_hand_candidates(side, t, obj, c, com=com) for t, c in families]
    with _threads(cfgs[0].threads):
        problems, poses = _stacked_main_phase([(side, t, c) for t, c in families], obj, com)
        out = []
        for problem, pose, c in zip(problems, poses, cfgs):
            _run_adam([pose], lambda search, pr=problem, po=pose, cc=c: _weighted(_terms(pr, po, cc, search=search),
                                                                                    cc, closing=True),
                      c, joints_only=True, steps=c.close_steps)
            out.append(_ranked(problem, pose, c))
        return out


def optimise_hands_with_pinch(targets_left, targets_right, pinch_left, pinch_right, obj, cfg: GraspOptConfig,
                              pinch_cfg: GraspOptConfig, com=None) -> list[tuple[list[HandGrasp], list[dict]]]:
    """Both hands' wrap batches (``targets_*``, ``cfg``) and both pinch families (``pinch_*``, two
    face points each, ``pinch_cfg``) in one stacked pass of the main phase, then each pair's closing
    phase as ``optimise_hands_candidates`` runs it: the same candidates as that function on the two
    pairs one after the other (tested), at less cost (``optimise_hand_families``). The configs must
    be ``families_stackable``. Returns (grasps, terms) of the left and right wrap batches, then of
    the left and right pinch families."""
    if not families_stackable([cfg, pinch_cfg]):
        raise ValueError("optimise_hands_with_pinch: the two configs cannot share a pass (families_stackable)")
    cfgs = [cfg, cfg, pinch_cfg, pinch_cfg]
    with _threads(cfg.threads):
        problems, poses = _stacked_main_phase(list(zip(("left", "right") * 2, (targets_left, targets_right,
                                                                             pinch_left, pinch_right), cfgs)), obj, com)
        for a, c in ((0, cfg), (2, pinch_cfg)):
            left, right, pl, pr = problems[a], problems[a + 1], poses[a], poses[a + 1]
            _run_adam([pl, pr], lambda search, L=left, R=right, PL=pl, PR=pr, C=c: torch.cat(
                [_weighted(t, C, closing=True) for t in _both_terms(L, R, PL, PR, C, search)]),
                c, joints_only=True, steps=c.close_steps)
        return [_ranked(pr, po, c) for pr, po, c in zip(problems, poses, cfgs)]


def _stacked_main_phase(specs: list[tuple[str, np.ndarray, GraspOptConfig]], obj, com=None
                        ) -> tuple[list[HandProblem], list[_Pose]]:
    """The main phase of several families ((side, targets, config) each, ``families_stackable``) in
    one stacked pass: each family's problem and seeds as its own run builds them (one shared
    surface, sampled with the first config), Adam on all of them under the first config's loop
    settings, each family's energy its own. Returns the problems and the optimised poses."""
    first = specs[0][2]
    torch.manual_seed(first.seed)
    surface = object_surface(obj, first, com)
    problems = [hand_problem(side, t, surface, c) for side, t, c in specs]
    poses = [_Pose(pr, surface, c, np.random.default_rng(c.seed)) for pr, (_, _, c) in zip(problems, specs)]

    def energy(search):
        terms = _family_terms(problems, poses, first, search)
        return torch.cat([_weighted(t, c) for t, (_, _, c) in zip(terms, specs)])

    _run_adam(poses, energy, first)
    return problems, poses


def _family_terms(problems: list[HandProblem], poses: list[_Pose], cfg: GraspOptConfig,
                  search: NearestSearch | None = None) -> list[dict]:
    """``_terms`` of several families in one stacked pass (``optimise_hand_families``,
    ``optimise_hands_with_pinch``). Where both hands are among them, every pose runs through the
    right hand's geometry, a left pose with its base rotation reflected and its true frames
    recovered as F @ M4, as ``_both_terms``."""
    sides = {pr.side for pr in problems}
    mirror = len(sides) > 1
    ref = next(pr for pr in problems if pr.side == "right") if mirror else problems[0]
    geo = ref.geo
    rot = torch.cat([rotation_6d_to_matrix(p.d6) @ _MIRROR if mirror and pr.side == "left" else
                     rotation_6d_to_matrix(p.d6) for pr, p in zip(problems, poses)])
    q = torch.cat([p.q for p in poses])
    frames = geo.hand.fk(torch.cat([p.pos for p in poses]), rot, q)
    parts = [(pr.targets_t, pr.obj.non_contact) for pr in problems]
    sizes = [int(p.q.shape[0]) for p in poses]
    out = stacked_hand_terms(geo, frames, q, parts, ref.obj, cfg.weights.pad, cfg.repulsion_margin,
                             search, key="both/families" if mirror else f"{ref.side}/families", sizes=sizes)
    start = 0
    for t, pr, p, n in zip(out, problems, poses, sizes):
        f = frames[start:start + n]
        t["_frames"], t["_q"] = (f @ _MIRROR4 if mirror and pr.side == "left" else f), p.q
        start += n
    return out


def optimise_hand(side: str, targets, obj, cfg: GraspOptConfig | None = None, non_contact=None,
                  com=None) -> HandGrasp:
    """The best single-hand grasp (the paper's per-hand ContactGrasp step)."""
    return optimise_hand_candidates(side, targets, obj, cfg, non_contact, com)[0][0]


def _pair_terms(tl: dict, tr: dict, left: HandProblem, right: HandProblem, com, il=None, ir=None) -> dict:
    """Inter-hand, balance and opposition terms for left pose il[k] paired with right pose ir[k]."""
    il = torch.arange(tl["_cand"].shape[0]) if il is None else il
    ir = torch.arange(tr["_cand"].shape[0]) if ir is None else ir
    inter = inter_hand_penetration(tl["_query"][il], tl["_query_radii"], tr["_query"][ir], tr["_query_radii"])
    cl = E.matched_centroid(tl["_cand"], left.targets_t)[il]
    cr = E.matched_centroid(tr["_cand"], right.targets_t)[ir]
    nl = left.geo.hand.palm_pose(tl["_frames"])[1][il]
    nr = right.geo.hand.palm_pose(tr["_frames"])[1][ir]
    return {"inter_hand": inter, "balance": E.balance_energy(cl, cr, com), "opposition": E.opposition_energy(nl, nr)}


def _pair_total(el, er, extra: dict, cfg: GraspOptConfig) -> torch.Tensor:
    return el + er + sum(getattr(cfg.weights, k) * v for k, v in extra.items())


def _bimanual_energy(pl, pr, left: HandProblem, right: HandProblem, com, cfg: GraspOptConfig,
                     search: NearestSearch | None = None, closing: bool = False) -> torch.Tensor:
    """(B,) joint energy of left pose b with right pose b, for the optimiser loop."""
    tl, tr = _both_terms(left, right, pl, pr, cfg, search)
    return _pair_total(_weighted(tl, cfg, closing), _weighted(tr, cfg, closing),
                       _pair_terms(tl, tr, left, right, com), cfg)


def _best_pair(pl, pr, left: HandProblem, right: HandProblem, com, cfg: GraspOptConfig):
    """Re-pair the optimised poses: the best (left i, right j) over all B x B combinations."""
    _close(left, pl, cfg), _close(right, pr, cfg)
    tl, tr = _terms(left, pl, cfg, clip=True), _terms(right, pr, cfg, clip=True)
    el, er = _weighted(tl, cfg), _weighted(tr, cfg)
    B = el.shape[0]
    il, ir = torch.arange(B).repeat_interleave(B), torch.arange(B).repeat(B)
    extra = _pair_terms(tl, tr, left, right, com, il, ir)
    total = _pair_total(el[il], er[ir], extra, cfg)
    k = int(torch.argmin(total))
    i, j = int(il[k]), int(ir[k])
    summary = {f"left/{n}": v for n, v in _summary(tl, el, i).items()}
    summary.update({f"right/{n}": v for n, v in _summary(tr, er, j).items()})
    summary.update({n: float(v[k]) for n, v in extra.items()})
    summary["total"] = float(total[k])
    return _to_grasp(left, tl, i, summary["total"], cfg), _to_grasp(right, tr, j, summary["total"], cfg), summary


def optimise_bimanual(targets_left, targets_right, obj, cfg: GraspOptConfig | None = None, com=None,
                      ) -> tuple[HandGrasp, HandGrasp, dict[str, float]]:
    """Both hands optimised jointly: (left grasp, right grasp, per-term energies of the best pair).

    Adds to the two hands' energies the inter-hand penetration, the balance distance of their
    contact centroids' midpoint from the gravity line through the centre of mass, and the palm
    opposition term. During Adam, left seed b is paired with right seed b; the result is the best
    of all B x B pairings of the optimised poses. The paper optimises each hand alone (its Sec. 5
    names joint optimisation as future work); this mode is the extension."""
    cfg = cfg or GraspOptConfig()
    with _threads(cfg.threads):
        return _optimise_bimanual(targets_left, targets_right, obj, cfg, com)


def _optimise_bimanual(targets_left, targets_right, obj, cfg: GraspOptConfig, com):
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    surface = object_surface(obj, cfg, com)
    left = hand_problem("left", targets_left, surface, cfg)
    right = hand_problem("right", targets_right, surface, cfg)
    com_t = torch.as_tensor(surface.com, dtype=torch.float32)
    pl, pr = _Pose(left, surface, cfg, rng), _Pose(right, surface, cfg, rng)
    _run_adam([pl, pr], lambda search: _bimanual_energy(pl, pr, left, right, com_t, cfg, search=search), cfg)
    _run_adam([pl, pr], lambda search: _bimanual_energy(pl, pr, left, right, com_t, cfg, search=search, closing=True),
              cfg, joints_only=True, steps=cfg.close_steps)
    with torch.no_grad():
        return _best_pair(pl, pr, left, right, com_t, cfg)
