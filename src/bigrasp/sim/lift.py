"""The lift test of paper Sec. 4.4: grasp the object resting on the ground and raise the hands 15 cm.

Protocol (the paper gives only "move the hands upwards to 15 cm above the ground and evaluate if
the object tilts or drops"; the rest is our interpretation):
1. The object rests on a ground plane with its lowest collision point on z = 0; the grasps are
   shifted by the same offset. Each hand is a floating body held by a fixed constraint whose pivot
   we move (``changeConstraint(maxForce=...)``).
2. ``close_mode="target"`` (the default, and the fallback without a flexion mask): hands start
   backed off along palm -> contact centroid with fingers at ``open_fraction`` of the optimised
   angles, move in (``press`` past the pose), then close by POSITION_CONTROL to the optimised angles
   plus ``squeeze`` rad further along the closing direction (with ``clear_penetration``, the pose is
   first moved back along that direction until the hand at the optimised angles keeps
   ``clearance`` from the object). ``close_mode="autograsp"`` (GraspIt!'s
   autograsp; needs a flexion mask): flexion joints preshaped to ``preshape`` of the optimised
   angles, the hand moved kinematically along its palm normal out of any penetration (or up to
   ``max_advance`` in, until ``clearance`` from the object; ``bigrasp.sim.placement``), started
   ``backoff`` further back, moved in, and every flexion joint (thumb CMC/MCP/IP included) driven
   toward its upper limit with motor force ``finger_force``, wrapping until the object stops it.
   With ``hold_object_while_closing`` (default) the object is pinned where it rests (a fixed
   constraint) while the hands approach and close, as GraspIt!'s static-object grasp closing does,
   and released before the lift: closing fingers then cannot drag or tip it before it is held.
3. The hands rise ``lift_height`` at ``lift_speed`` and hold ``hold_time`` s.
4. Success: the object rose >= ``success_height``, tilted <= ``max_tilt_deg`` and was not dropped
   (still touching a hand and off the ground). Optional DexGraspNet-style push test: from the held
   state, a force of ``push_accel`` * mass along each of ±x, ±y, ±z for ``push_time`` s; a direction
   holds if the object moved < ``push_max_shift`` m and still touches a hand.
5. With ``stop_when_dropped`` (off by default; the simulated check of the grasp study turns it on),
   the lift and hold end early once the object rests on the ground with no part of a hand within
   ``drop_margin`` of it: the hands only rise from there, so the test can only fail (``dropped``),
   and the rest of it is not simulated (``stopped_early``).
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pybullet as p

from bigrasp.configs import require_positive
from bigrasp.errors import InputError
from bigrasp.grasp.types import HandGrasp
from bigrasp.sim import placement, scene
from bigrasp.sim.object_body import ObjectBodyConfig, load_object, prepare_object
from bigrasp.sim.render import render_png

PUSH_DIRECTIONS = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0),
                   "+z": (0, 0, 1), "-z": (0, 0, -1)}


@dataclass
class LiftConfig:
    # 1/480 s and 150 solver iterations, not PyBullet's 1/240 and our earlier 30: with an unconverged
    # solver the friction constraints are weaker than Coulomb's law and grasped objects creep and
    # turn in the hands during the lift. Re-simulating the 80 optimised grasps of the default test
    # objects (issue 4, session 10): 34/80 lifts at 1/240 s + 30 iterations, 43 (+100), 44 (+150);
    # at 0.0020833 s: 36 (+30), 38 (+60), 46 (+100), 48 (+150), 48 (+200), and at exactly 1/480 s
    # + 150, 46 (one lift is that chaotic); 1/960 s + 30: 32. `bigrasp bench` sim_lift_s 1.05 s
    # instead of 0.38 s.
    time_step: float = 1.0 / 480.0
    solver_iterations: int = 150
    settle_time: float = 0.05
    approach_time: float = 0.15
    close_time: float = 0.35
    lift_height: float = 0.15          # m, paper: "15 cm above the ground"
    lift_speed: float = 0.3            # m/s
    hold_time: float = 0.4
    backoff: float = 0.02              # m along the approach direction
    press: float = 0.0                 # m the palm is driven past its pose along the approach direction
    open_fraction: float = 0.0         # start fingers at this fraction of the optimised angles
    squeeze: float = 0.15              # rad (m for prismatic) past the optimised angles
    finger_force: float = 5.0          # motor force/torque limit per joint
    close_mode: str = "target"         # "autograsp": close flexion joints to their limits until blocked;
                                       # "target": drive to the optimised angles + squeeze (the old test)
    preshape: float = 0.7              # autograsp: flexion joints start at this fraction of the optimised angles
    clearance: float = 0.001           # autograsp: m every hand link keeps from the object before closing
    max_backoff: float = 0.04          # autograsp: m the hand may be backed out of the object
    max_advance: float = 0.01          # autograsp: m a clear hand may advance toward the object
    clear_penetration: bool = False    # target: first back the hand (at the optimised angles) out of the object
    hold_object_while_closing: bool = True  # object pinned in place (fixed constraint) until the fingers closed
    hand_max_force: float = 500.0      # N, the constraint holding each hand
    hand_friction: float = 1.2
    ground_friction: float = 0.8
    success_height: float = 0.13
    max_tilt_deg: float = 15.0
    push_test: bool = False
    push_accel: float = 0.5 * 9.81     # m/s^2 times the object mass
    push_time: float = 0.25
    push_max_shift: float = 0.02
    stop_when_dropped: bool = False    # end the lift once the object lies on the ground, out of the hands' reach
    drop_margin: float = 0.03          # m: no hand link this close to the object (a finger under a handle could still hook it)
    render_size: tuple[int, int] = (320, 240)
    object: ObjectBodyConfig = field(default_factory=ObjectBodyConfig)

    def validate(self) -> None:
        """Values the simulation cannot run with, caught where the config is read (not after VHACD)."""
        positive = ("time_step", "lift_height", "lift_speed", "finger_force", "hand_max_force", "success_height",
                    "max_tilt_deg", "push_time")
        non_negative = ("settle_time", "approach_time", "close_time", "hold_time", "backoff", "press", "squeeze",
                        "hand_friction", "ground_friction", "drop_margin", "clearance", "max_backoff", "max_advance",
                        "push_accel", "push_max_shift")
        require_positive(self, "lift", positive + ("solver_iterations",))
        require_positive(self, "lift", non_negative, allow_zero=True)
        if self.close_mode not in ("autograsp", "target"):
            raise ValueError(f"lift.close_mode must be 'autograsp' or 'target', got {self.close_mode!r}")
        if not 0.0 <= self.open_fraction <= 1.0 or not 0.0 <= self.preshape <= 1.0:
            raise ValueError(f"lift.open_fraction and lift.preshape must be in [0, 1], got {self.open_fraction} "
                             f"and {self.preshape}")


@dataclass
class LiftResult:
    success: bool
    lift_height: float                  # m the object rose
    hand_rise: float                    # m the hands rose
    tilt_deg: float
    dropped: bool
    n_contacts: dict[str, int]
    contact_points: dict[str, list]     # side -> (n, 3) points in the shifted world frame
    push: dict[str, bool] | None
    timings: dict[str, float]
    n_steps: int
    object_mass: float
    decomposition: str
    cache_hit: bool
    z_shift: float                      # the offset added to the mesh frame's z
    render_path: str | None = None
    stopped_early: bool = False         # ``stop_when_dropped`` ended the lift: a certain drop

    def to_dict(self) -> dict:
        return asdict(self)


def _steps(seconds: float, dt: float) -> int:
    return max(1, int(round(seconds / dt)))


def _squeezed_target(q: np.ndarray, q_open: np.ndarray, squeeze: float, lo, hi,
                     mask: np.ndarray | None) -> np.ndarray:
    """Optimised angles pushed ``squeeze`` further along the closing direction: +1 on the joints of
    ``mask`` (the hand's flexion joints; positive = closing) or, without a mask, open -> target."""
    direction = np.sign(q - q_open) if mask is None else np.asarray(mask, dtype=float).reshape(-1)
    return np.clip(q + squeeze * direction, lo, hi)


def _approach_direction(g: HandGrasp, com: np.ndarray) -> np.ndarray:
    """Unit vector from the palm to the contact centroid (or to the centre of mass)."""
    pos = np.asarray(g.position, dtype=float)
    target = np.asarray(g.contact_points).reshape(-1, 3).mean(0) if g.contact_points is not None \
        and np.size(g.contact_points) else com
    d = target - pos
    n = np.linalg.norm(d)
    return d / n if n > 1e-9 else np.zeros(3)


def _check_grasps(grasps: list[HandGrasp], hand_urdfs: dict) -> None:
    if not grasps:
        raise InputError("grasps", "no hand grasp given")
    sides = [g.side for g in grasps]
    if len(set(sides)) != len(sides):
        raise InputError("grasps", f"one grasp per side expected, got {sides}")
    for g in grasps:
        if g.side not in hand_urdfs:
            raise InputError("hand_urdfs", f"no URDF for side {g.side!r}")


def _run(cid, n, fn=None, stop=None) -> tuple[int, bool]:
    """Step ``n`` times, calling ``fn(i)`` before each step; with ``stop``, end early (returning
    True) as soon as ``stop(i)`` is true after a step. Returns (steps taken, stopped)."""
    for i in range(n):
        if fn is not None:
            fn(i)
        p.stepSimulation(physicsClientId=cid)
        if stop is not None and stop(i):
            return i + 1, True
    return n, False


def _out_of_reach(cid, obj, hands, plane, margin: float) -> bool:
    """The object rests on the ground and no link of any hand is within ``margin`` of it."""
    if not len(scene.contacts_with(cid, obj, plane)):
        return False
    return not any(p.getClosestPoints(obj, h.body, margin, physicsClientId=cid) for h in hands)


def _pin(cid, obj) -> int:
    """A fixed constraint holding the object at its current pose (removed with ``removeConstraint``)."""
    pos, orn = scene.object_pose(cid, obj)
    return p.createConstraint(obj, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], pos.tolist(),
                              childFrameOrientation=orn.tolist(), physicsClientId=cid)


def _lift_phases(cid, hands, starts, goals, targets, cfg: LiftConfig, obj=None, plane=None) -> tuple[int, bool]:
    """Settle, approach, close, lift and hold; returns (steps, stopped early by ``stop_when_dropped``)."""
    dt, steps = cfg.time_step, 0
    pin = _pin(cid, obj) if cfg.hold_object_while_closing and obj is not None else None
    for h, q_open in zip(hands, targets["open"]):
        scene.drive_hand_joints(cid, h, q_open, cfg.finger_force)
    steps += _run(cid, _steps(cfg.settle_time, dt))[0]
    n_app = _steps(cfg.approach_time, dt)
    steps += _run(cid, n_app, lambda i: [scene.move_hand(cid, h, s + (g - s) * (i + 1) / n_app, cfg.hand_max_force)
                                         for h, s, g in zip(hands, starts, goals)])[0]
    for h, q in zip(hands, targets["close"]):
        scene.drive_hand_joints(cid, h, q, cfg.finger_force)
    steps += _run(cid, _steps(cfg.close_time, dt))[0]
    if pin is not None:
        p.removeConstraint(pin, physicsClientId=cid)
    stop = None
    if cfg.stop_when_dropped and obj is not None and plane is not None:
        every = max(1, _steps(0.025, dt))        # looked at every 25 ms of simulated time
        stop = lambda i: i % every == every - 1 and _out_of_reach(cid, obj, hands, plane, cfg.drop_margin)  # noqa: E731
    n_lift = _steps(cfg.lift_height / cfg.lift_speed, dt)
    up = np.array([0.0, 0.0, cfg.lift_height])
    n, stopped = _run(cid, n_lift, lambda i: [scene.move_hand(cid, h, g + up * (i + 1) / n_lift, cfg.hand_max_force)
                                              for h, g in zip(hands, goals)], stop)
    if stopped:
        return steps + n, True
    n, stopped = _run(cid, _steps(cfg.hold_time, dt), None, stop)
    return steps + n + n_lift, stopped


def _held(cid, obj, hands, plane) -> bool:
    touching = any(len(scene.contacts_with(cid, obj, h.body)) for h in hands)
    return touching and not len(scene.contacts_with(cid, obj, plane))


def _push_test(cid, obj, hands, plane, mass, cfg: LiftConfig) -> tuple[dict[str, bool], int]:
    state = p.saveState(physicsClientId=cid)
    out, steps, n = {}, 0, _steps(cfg.push_time, cfg.time_step)
    for name, d in PUSH_DIRECTIONS.items():
        p.restoreState(stateId=state, physicsClientId=cid)
        start, _ = scene.object_pose(cid, obj)
        force = (cfg.push_accel * mass * np.asarray(d, dtype=float)).tolist()
        steps += _run(cid, n, lambda i: p.applyExternalForce(
            obj, -1, force, scene.object_pose(cid, obj)[0].tolist(), p.WORLD_FRAME, physicsClientId=cid))[0]
        shift = np.linalg.norm(scene.object_pose(cid, obj)[0] - start)
        out[name] = bool(shift < cfg.push_max_shift and _held(cid, obj, hands, plane))
    p.restoreState(stateId=state, physicsClientId=cid)
    return out, steps


def _setup_target(cid, h, g: HandGrasp, q, shift, com, lo, hi, cfg: LiftConfig, mask, obj=None):
    """The "target" close: (start, goal, open angles, close targets) of one hand."""
    d = _approach_direction(g, com)
    pose = np.asarray(g.position, dtype=float) + shift
    if cfg.clear_penetration and obj is not None:
        scene.set_hand_joints(cid, h, np.clip(q, lo, hi))
        pose = placement.clear_hand(cid, h, pose, d, [obj], cfg.clearance, max_back=cfg.max_backoff,
                                    max_advance=0.0)
    goal, start = pose + cfg.press * d, pose - cfg.backoff * d
    q_open = np.clip(cfg.open_fraction * q, lo, hi)
    return start, goal, q_open, _squeezed_target(q, q_open, cfg.squeeze, lo, hi, mask)


def _setup_autograsp(cid, h, g: HandGrasp, q, shift, obj, lo, hi, cfg: LiftConfig, mask):
    """The autograsp close: preshape, clear penetration along the palm normal, close to the limits."""
    d = placement.palm_normal(g.quaternion)
    q_open = placement.preshape(q, mask, cfg.preshape, lo, hi)
    scene.set_hand_joints(cid, h, q_open)
    safe = placement.clear_hand(cid, h, np.asarray(g.position, dtype=float) + shift, d, [obj],
                                cfg.clearance, max_back=cfg.max_backoff, max_advance=cfg.max_advance)
    return safe - cfg.backoff * d, safe + cfg.press * d, q_open, placement.closing_target(q, mask, lo, hi)


def _setup_hands(cid, grasps, hand_urdfs, shift, com, cfg: LiftConfig, flexion_masks, obj=None):
    """Load each hand at its start pose with its fingers open; return the hands, their start and
    goal pivots and the open/close joint targets (see the module docstring, step 2)."""
    if cfg.close_mode not in ("autograsp", "target"):
        raise InputError("close_mode", f"expected 'autograsp' or 'target', got {cfg.close_mode!r}")
    hands, starts, goals, targets = [], [], [], {"open": [], "close": []}
    for g in grasps:
        q = np.asarray(g.joints, dtype=float).reshape(-1)
        h = scene.load_hand(cid, g.side, Path(hand_urdfs[g.side]), np.asarray(g.position, dtype=float) + shift,
                            g.quaternion, len(q), cfg.hand_friction)
        lo, hi = scene.joint_limits(cid, h.body, h.joints)
        mask = None if flexion_masks is None else flexion_masks.get(g.side)
        if cfg.close_mode == "autograsp" and mask is not None and obj is not None:
            start, goal, q_open, q_close = _setup_autograsp(cid, h, g, q, shift, obj, lo, hi, cfg, mask)
        else:
            start, goal, q_open, q_close = _setup_target(cid, h, g, q, shift, com, lo, hi, cfg, mask, obj)
        scene.place_base(cid, h.body, start, h.orientation)
        scene.move_hand(cid, h, start, cfg.hand_max_force)
        scene.set_hand_joints(cid, h, q_open)
        hands.append(h), starts.append(start), goals.append(goal)
        targets["open"].append(q_open)
        targets["close"].append(q_close)
    return hands, starts, goals, targets


def lift_test(mesh_path: str | Path, grasps: list[HandGrasp], hand_urdfs: dict[str, Path],
              cfg: LiftConfig | None = None, *, mass: float | None = None,
              render_path: str | Path | None = None,
              flexion_masks: dict[str, np.ndarray] | None = None) -> LiftResult:
    """Run the lift test of one (single- or two-hand) grasp on the mesh; see the module docstring.

    ``flexion_masks`` (side -> (J,) bool, e.g. ``bigrasp.hands.flexion_mask``) says which joints the
    squeeze closes further; without it the squeeze follows the open -> optimised direction."""
    cfg = cfg or LiftConfig()
    _check_grasps(grasps, hand_urdfs)
    t0 = time.perf_counter()
    asset = prepare_object(mesh_path, cfg.object, mass=mass)
    t1 = time.perf_counter()
    shift = np.array([0.0, 0.0, -asset.z_min])
    with scene.direct_client(cfg.time_step, cfg.solver_iterations) as cid:
        plane = scene.add_ground(cid, cfg.ground_friction)
        obj = load_object(cid, asset, cfg.object, shift)
        hands, starts, goals, targets = _setup_hands(cid, grasps, hand_urdfs, shift, asset.center_of_mass,
                                                     cfg, flexion_masks, obj)
        pos0, orn0 = scene.object_pose(cid, obj)
        t2 = time.perf_counter()
        steps, stopped = _lift_phases(cid, hands, starts, goals, targets, cfg, obj, plane)
        pos1, orn1 = scene.object_pose(cid, obj)
        rise, tilt = float(pos1[2] - pos0[2]), scene.rotation_angle_deg(orn0, orn1)
        dropped = not _held(cid, obj, hands, plane)
        cps = {h.side: scene.contacts_with(cid, obj, h.body) for h in hands}
        push = None
        if cfg.push_test and not stopped:
            push, n_push = _push_test(cid, obj, hands, plane, asset.mass, cfg)
            steps += n_push
        t3 = time.perf_counter()
        if render_path is not None:
            render_png(cid, pos1, cfg.render_size, render_path)
        t4 = time.perf_counter()
    success = bool(rise >= cfg.success_height and tilt <= cfg.max_tilt_deg and not dropped)
    timings = {"prepare_s": t1 - t0, "setup_s": t2 - t1, "sim_s": t3 - t2, "render_s": t4 - t3,
               "total_s": time.perf_counter() - t0}
    return LiftResult(success, rise, cfg.lift_height, tilt, dropped,
                      {s: int(len(c)) for s, c in cps.items()}, {s: c.tolist() for s, c in cps.items()},
                      push, timings, steps, asset.mass, asset.method, asset.cache_hit,
                      float(shift[2]), str(render_path) if render_path is not None else None, stopped)
