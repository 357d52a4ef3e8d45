"""The lift test of paper Sec. 4.4: grasp the object resting on the ground, raise the hands 15 cm and
see whether it "tilts or drops".

The paper gives only that sentence; the physics below is ours, built so that a verdict is a
property of the grasp (bounded, human-scale forces; no start inside the object; no jolt) and the
quantities behind it are reported with it (``LiftResult``).

1. Scene: a ground plane; the object (its convex decomposition, ``bigrasp.sim.object_body``) with
   its lowest collision point on z = 0, the grasps shifted with it. Each hand is loaded *where the
   synthesised pose puts it*, joints at the optimised angles, its base held by a fixed constraint
   whose force is bounded by ``arm_force`` (of the order of what a person's arm holds steady).
   ``reverse_load_order`` loads the hands in the other order (a stable grasp does not care).
2. Start penetration: before any step, the deepest overlap of any hand link with the object's
   collision shape (and with the ground). Deeper than ``max_start_penetration`` the grasp is
   ``infeasible``: that is its outcome, and nothing is simulated (the solver would push it apart).
3. Close: with the object pinned where it rests (``hold_object_while_closing``), the fingers close
   toward targets ``close_depth`` inside the object, each joint's motor bounded by the human-scale
   torque of ``bigrasp.sim.grip`` (no target within ``limit_margin`` of a joint limit).
4. Release: the pin's force fades linearly to zero over ``release_time`` and the pin is removed; the
   object's slip and turn relative to the hand (the first hand's base frame) over the
   ``slip_window`` after that are reported.
5. Lift ``lift_height`` at ``lift_speed`` on average, along a half-cosine (no jerk at the start: a
   step in speed would load the grip with an impulse no arm gives), hold ``hold_time``. Success: the object rose at least
   ``success_height``, its vertical axis tilted at most ``max_tilt_deg`` and it is held (touches a
   hand, not the ground). A turn about the vertical (yaw) is reported, not failed.
6. Grip: the summed normal force of all hand-object contacts, sampled every ``grip_sample_time``;
   the peak over closing, lift and hold and the mean over the last ``grip_hold_window`` of the
   hold, both over the object's weight.
7. Optional disturbance (``push_test``, DexGraspNet's six directions): from the held state, a force
   of ``push_accel`` * mass along each of +-x, +-y, +-z for ``push_time``; a direction holds if the
   object moved less than ``push_max_shift`` and is still held. Run only after a successful lift.
8. With ``stop_when_dropped`` (the simulated check's speed-up) the lift ends once the object lies on
   the ground with no hand within ``drop_margin``: from there it can only fail (``stopped_early``).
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
from bigrasp.sim import scene
from bigrasp.sim.grip import GripLimits, closing_targets, grip_limits
from bigrasp.sim.object_body import ObjectBodyConfig, load_object, prepare_object
from bigrasp.sim.render import framing_distance, render_rgb, save_strip

PUSH_DIRECTIONS = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0),
                   "+z": (0, 0, 1), "-z": (0, 0, -1)}
OUTCOMES = ("lifted", "dropped", "tilted", "not_lifted", "infeasible")
GRAVITY = 9.81


@dataclass
class LiftConfig:
    time_step: float = 1.0 / 480.0     # s; with 150 solver iterations friction converges (see docs/lift_test.md)
    solver_iterations: int = 150
    settle_time: float = 0.05          # s, fingers held at the optimised angles
    close_time: float = 0.3            # s, fingers closing toward their targets
    release_time: float = 0.1          # s over which the pin's force fades to zero
    slip_window: float = 0.02          # s after the release over which slip and turn are measured
    lift_height: float = 0.15          # m, paper: "15 cm above the ground"
    lift_speed: float = 0.2            # m/s on average; a half-cosine profile (peak 1.3 m/s^2 for 15 cm)
    hold_time: float = 0.4             # s
    fingertip_force: float = 8.0       # N per digit through each joint's lever (bigrasp.sim.grip)
    abduction_share: float = 0.5       # abduction torque as a share of its chain's first flexion joint
    close_depth: float = 0.005         # m the closing targets put each fingertip inside the object
    limit_margin: float = 0.05         # rad (m for prismatic) every target keeps from the joint limits
    arm_force: float = 100.0           # N (N m for the turn) bounding the constraint that holds each hand
    max_start_penetration: float = 0.002  # m; deeper at the start = infeasible
    hold_object_while_closing: bool = True  # the object pinned where it rests until the release
    pin_force: float = 200.0           # N, the pin's force bound before it fades
    reverse_load_order: bool = False   # load the hands in the other order
    hand_friction: float = 1.0         # PyBullet multiplies it with the object's (0.8): 0.8 skin on a dry surface
    ground_friction: float = 0.8
    success_height: float = 0.13
    max_tilt_deg: float = 15.0
    grip_sample_time: float = 0.005    # s between grip force samples
    grip_hold_window: float = 0.2      # s at the end of the hold that the holding grip averages
    push_test: bool = True             # Table 1's second, stricter column (``push_ok``)
    push_accel: float = 0.5 * GRAVITY  # m/s^2 times the object mass
    push_time: float = 0.25
    push_max_shift: float = 0.02
    stop_when_dropped: bool = False    # end the lift once the object lies on the ground, out of the hands' reach
    drop_margin: float = 0.03          # m: no hand link this close to the object (a finger under a handle could still hook it)
    render_size: tuple[int, int] = (480, 360)   # each picture of sim.png's before/after strip
    object: ObjectBodyConfig = field(default_factory=ObjectBodyConfig)

    def validate(self) -> None:
        """Values the simulation cannot run with, caught where the config is read (not after VHACD)."""
        positive = ("time_step", "lift_height", "lift_speed", "fingertip_force", "arm_force", "success_height",
                    "max_tilt_deg", "push_time", "pin_force", "grip_sample_time")
        non_negative = ("settle_time", "close_time", "release_time", "slip_window", "hold_time", "close_depth",
                        "limit_margin", "max_start_penetration", "abduction_share", "hand_friction",
                        "ground_friction", "drop_margin", "push_accel", "push_max_shift", "grip_hold_window")
        require_positive(self, "lift", positive + ("solver_iterations",))
        require_positive(self, "lift", non_negative, allow_zero=True)
        self.object.validate()


@dataclass
class LiftResult:
    success: bool
    outcome: str                        # one of OUTCOMES
    lift_height: float                  # m the object rose
    hand_rise: float                    # m the hands were asked to rise
    tilt_deg: float                     # angle of the object's vertical axis, before -> after
    yaw_deg: float                      # turn about the vertical, before -> after
    dropped: bool
    start_penetration: float            # m, deepest hand-object overlap before any step
    start_ground_penetration: float     # m, deepest hand-ground overlap before any step
    start_hand_penetration: float       # m, deepest overlap of the two hands before any step
    grip_peak_over_weight: float | None     # summed hand-object normal force / (m g): peak
    grip_hold_over_weight: float | None     # ... mean over the end of the hold
    release_slip: float | None          # m the object moved in the first hand's frame after the release
    release_turn_deg: float | None      # deg it turned in that frame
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
    joints_at_limit: int = 0            # finger joints within 0.01 rad of a limit at the end of closing
    # what each hand link does to the object (side -> link -> [fx, fy, fz, normal, downward normal], N,
    # ``scene.link_loads``) at the end of the slip window after the release ("released", the object
    # on the ground) and at the end of the hold ("held")
    link_loads: dict = field(default_factory=dict)
    press_over_weight: float | None = None          # the hands' downward normal force / weight, released
    held_support_over_weight: float | None = None   # the hands' summed vertical force / weight, held (1: carried)

    @property
    def push_ok(self) -> bool | None:
        """All six disturbance directions held (None when the disturbance test did not run)."""
        return None if self.push is None else bool(all(self.push.values()))

    def to_dict(self) -> dict:
        return {**asdict(self), "push_ok": self.push_ok}


def _steps(seconds: float, dt: float) -> int:
    return max(1, int(round(seconds / dt)))


def _check_grasps(grasps: list[HandGrasp], hand_urdfs: dict) -> None:
    if not grasps:
        raise InputError("grasps", "no hand grasp given")
    sides = [g.side for g in grasps]
    if len(set(sides)) != len(sides):
        raise InputError("grasps", f"one grasp per side expected, got {sides}")
    for g in grasps:
        if g.side not in hand_urdfs:
            raise InputError("hand_urdfs", f"no URDF for side {g.side!r}")


def _run(cid, n, fn=None, stop=None, after=None) -> tuple[int, bool]:
    """Step ``n`` times, calling ``fn(i)`` before and ``after(i)`` after each step; with ``stop``,
    end early (returning True) as soon as ``stop(i)`` is true after a step. Returns (steps, stopped)."""
    for i in range(n):
        if fn is not None:
            fn(i)
        p.stepSimulation(physicsClientId=cid)
        if after is not None:
            after(i)
        if stop is not None and stop(i):
            return i + 1, True
    return n, False


def _out_of_reach(cid, obj, hands, plane, margin: float) -> bool:
    """The object rests on the ground and no link of any hand is within ``margin`` of it."""
    if not len(scene.contacts_with(cid, obj, plane)):
        return False
    return not any(p.getClosestPoints(obj, h.body, margin, physicsClientId=cid) for h in hands)


def _pin(cid, obj, force: float) -> int:
    """A fixed constraint holding the object at its current pose, bounded by ``force``."""
    pos, orn = scene.object_pose(cid, obj)
    pin = p.createConstraint(obj, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], pos.tolist(),
                             childFrameOrientation=orn.tolist(), physicsClientId=cid)
    p.changeConstraint(pin, maxForce=force, physicsClientId=cid)
    return pin


def _grip_force(cid, obj, hands) -> float:
    """Summed normal force (N) of every hand-object contact point."""
    return float(sum(c[9] for h in hands for c in p.getContactPoints(bodyA=obj, bodyB=h.body, physicsClientId=cid)))


def _pose_in_hand(cid, obj, hand) -> tuple[np.ndarray, np.ndarray]:
    """The object's pose in the frame of ``hand``'s base."""
    hp, ho = p.getBasePositionAndOrientation(hand.body, physicsClientId=cid)
    op, oo = p.getBasePositionAndOrientation(obj, physicsClientId=cid)
    ip, io = p.invertTransform(hp, ho)
    rp, ro = p.multiplyTransforms(ip, io, op, oo)
    return np.asarray(rp), np.asarray(ro)


class _Recorder:
    """Grip force samples (time, N) and the object's pose in the first hand's frame at marks."""

    def __init__(self, cid, obj, hands, every: int):
        self.cid, self.obj, self.hands, self.every = cid, obj, hands, max(1, every)
        self.samples: list[float] = []
        self.t = 0

    def __call__(self, _i=None) -> None:
        self.t += 1
        if self.t % self.every == 0:
            self.samples.append(_grip_force(self.cid, self.obj, self.hands))

    def pose(self):
        return _pose_in_hand(self.cid, self.obj, self.hands[0])


def _hold_phases(cid, obj, hands, targets, cfg: LiftConfig, rec: _Recorder) -> dict:
    """Settle, close and release; returns the steps taken, the finger joints at a limit at the end of
    closing and the slip measured after the release."""
    dt, steps = cfg.time_step, 0
    pin = _pin(cid, obj, cfg.pin_force) if cfg.hold_object_while_closing else None
    for h, q in zip(hands, targets["hold"]):
        scene.drive_hand_joints(cid, h, q, targets["torque"][h.side])
    steps += _run(cid, _steps(cfg.settle_time, dt), after=rec)[0]
    for h, q in zip(hands, targets["close"]):
        scene.drive_hand_joints(cid, h, q, targets["torque"][h.side])
    steps += _run(cid, _steps(cfg.close_time, dt), after=rec)[0]
    at_limit = _at_limits(cid, hands, targets)
    if pin is not None:
        n_rel = _steps(cfg.release_time, dt) if cfg.release_time > 0 else 0
        if n_rel:
            steps += _run(cid, n_rel, lambda i: p.changeConstraint(pin, maxForce=cfg.pin_force * (1 - (i + 1) / n_rel),
                                                                    physicsClientId=cid), after=rec)[0]
        p.removeConstraint(pin, physicsClientId=cid)
    p0, o0 = rec.pose()
    if cfg.slip_window > 0:
        steps += _run(cid, _steps(cfg.slip_window, dt), after=rec)[0]
    p1, o1 = rec.pose()
    return {"steps": steps, "slip": float(np.linalg.norm(p1 - p0)), "turn": scene.rotation_angle_deg(o0, o1),
            "at_limit": at_limit, "loads": _loads(cid, obj, hands)}


def _loads(cid, obj, hands) -> dict[str, dict[str, list[float]]]:
    return {h.side: scene.link_loads(cid, obj, h.body) for h in hands}


def _lift_phases(cid, hands, goals, cfg: LiftConfig, obj, plane, rec: _Recorder) -> tuple[int, bool, int]:
    """Lift and hold; returns (steps, stopped early by ``stop_when_dropped``, grip samples of the hold's end)."""
    dt = cfg.time_step
    stop = None
    if cfg.stop_when_dropped:
        every = max(1, _steps(0.025, dt))        # looked at every 25 ms of simulated time
        stop = lambda i: i % every == every - 1 and _out_of_reach(cid, obj, hands, plane, cfg.drop_margin)  # noqa: E731
    n_lift = _steps(cfg.lift_height / cfg.lift_speed, dt)
    up = np.array([0.0, 0.0, cfg.lift_height])
    frac = lambda i: 0.5 * (1.0 - np.cos(np.pi * (i + 1) / n_lift))   # noqa: E731  smooth start and stop
    n, stopped = _run(cid, n_lift, lambda i: [scene.move_hand(cid, h, g + up * frac(i), cfg.arm_force)
                                              for h, g in zip(hands, goals)], stop, rec)
    if stopped:
        return n, True, 0
    before = len(rec.samples)
    m, stopped = _run(cid, _steps(cfg.hold_time, dt), None, stop, rec)
    window = min(len(rec.samples) - before, max(1, int(round(cfg.grip_hold_window / (rec.every * dt)))))
    return n + m, stopped, window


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
    p.removeState(state, physicsClientId=cid)
    return out, steps


def default_grip(side: str, n_joints: int, cfg: LiftConfig) -> GripLimits:
    """The grip of ``bigrasp.sim.grip`` for the project's 20-joint hands; for any other hand (a test
    gripper) every joint bounded by ``fingertip_force`` (N or N m) and closed by ``close_depth``."""
    from bigrasp.hands.model import build_hand
    if side in ("right", "left"):
        model = build_hand(side)
        if len(model.joints) == n_joints:
            return grip_limits(model, cfg.fingertip_force, cfg.abduction_share)
    return GripLimits(np.full(n_joints, cfg.fingertip_force), np.ones(n_joints), np.arange(n_joints),
                      np.ones(n_joints, dtype=bool))


def _start_penetration(cid, hands, others: list[int]) -> float:
    """Deepest overlap (m, >= 0) of any hand link with any of ``others`` at the current state."""
    return max(0.0, -min([c[8] for h in hands for o in others
                          for c in p.getClosestPoints(h.body, o, 0.0, physicsClientId=cid)], default=0.0))


def _setup_hands(cid, grasps, hand_urdfs, shift, cfg: LiftConfig, grips: dict | None):
    """Load each hand at its synthesised pose with its joints at the optimised angles; return the
    hands (in ``grasps`` order), their base goals and the joint targets and torques."""
    order = list(reversed(grasps)) if cfg.reverse_load_order else list(grasps)
    loaded = {}
    for g in order:
        q = np.asarray(g.joints, dtype=float).reshape(-1)
        pos = np.asarray(g.position, dtype=float) + shift
        h = scene.load_hand(cid, g.side, Path(hand_urdfs[g.side]), pos, g.quaternion, len(q), cfg.hand_friction)
        lo, hi = scene.joint_limits(cid, h.body, h.joints)
        grip = (grips or {}).get(g.side) or default_grip(g.side, len(q), cfg)
        scene.move_hand(cid, h, pos, cfg.arm_force)
        scene.set_hand_joints(cid, h, q)
        loaded[g.side] = (h, pos, q, closing_targets(q, grip, lo, hi, cfg.close_depth, cfg.limit_margin),
                          grip.torque, lo, hi)
    hands = [loaded[g.side][0] for g in grasps]
    targets = {"hold": [loaded[g.side][2] for g in grasps], "close": [loaded[g.side][3] for g in grasps],
               "torque": {s: v[4] for s, v in loaded.items()}, "limits": {s: v[5:7] for s, v in loaded.items()}}
    return hands, [loaded[g.side][1] for g in grasps], targets


def _at_limits(cid, hands, targets) -> int:
    n = 0
    for h in hands:
        lo, hi = targets["limits"][h.side]
        q = np.array([s[0] for s in p.getJointStates(h.body, h.joints, physicsClientId=cid)])
        n += int(np.sum((q <= lo + 0.01) | (q >= hi - 0.01)))
    return n


def outcome(rise: float, tilt: float, dropped: bool, max_tilt_deg: float, success_height: float) -> str:
    """The verdict of a lift (step 5 of the module docstring), shared with the MuJoCo test."""
    if dropped:
        return "dropped"
    if tilt > max_tilt_deg:
        return "tilted"
    return "not_lifted" if rise < success_height else "lifted"


def lift_test(mesh_path: str | Path, grasps: list[HandGrasp], hand_urdfs: dict[str, Path],
              cfg: LiftConfig | None = None, *, mass: float | None = None,
              render_path: str | Path | None = None,
              grips: dict[str, GripLimits] | None = None) -> LiftResult:
    """Run the lift test of one (single- or two-hand) grasp on the mesh; see the module docstring.

    ``grips`` (side -> ``bigrasp.sim.grip.GripLimits``) bounds each hand's joint torques; by default
    ``default_grip``."""
    cfg = cfg or LiftConfig()
    _check_grasps(grasps, hand_urdfs)
    t0 = time.perf_counter()
    asset = prepare_object(mesh_path, cfg.object, mass=mass)
    t1 = time.perf_counter()
    shift = np.array([0.0, 0.0, -asset.z_min])
    weight = asset.mass * GRAVITY
    with scene.direct_client(cfg.time_step, cfg.solver_iterations) as cid:
        plane = scene.add_ground(cid, cfg.ground_friction)
        obj = load_object(cid, asset, cfg.object, shift)
        hands, goals, targets = _setup_hands(cid, grasps, hand_urdfs, shift, cfg, grips)
        pen, ground_pen = _start_penetration(cid, hands, [obj]), _start_penetration(cid, hands, [plane])
        hand_pen = max([_start_penetration(cid, [a], [b.body]) for i, a in enumerate(hands) for b in hands[i + 1:]],
                       default=0.0)
        pos0, orn0 = scene.object_pose(cid, obj)
        frames = []
        if render_path is not None:     # the strip's first picture: the grasp as loaded, before any step
            dist = framing_distance(cid, obj)
            frames.append(("as synthesised", render_rgb(cid, pos0, cfg.render_size, dist)))
        t2 = time.perf_counter()
        base = dict(hand_rise=cfg.lift_height, start_penetration=pen, start_ground_penetration=ground_pen,
                    start_hand_penetration=hand_pen,
                    object_mass=asset.mass, decomposition=asset.method, cache_hit=asset.cache_hit,
                    z_shift=float(shift[2]))
        if max(pen, ground_pen, hand_pen) > cfg.max_start_penetration:
            if render_path is not None:
                save_strip(frames, render_path)
            timings = {"prepare_s": t1 - t0, "setup_s": t2 - t1, "sim_s": 0.0, "render_s": 0.0,
                       "total_s": time.perf_counter() - t0}
            return LiftResult(False, "infeasible", 0.0, tilt_deg=0.0, yaw_deg=0.0, dropped=False,
                              grip_peak_over_weight=None, grip_hold_over_weight=None, release_slip=None,
                              release_turn_deg=None, n_contacts={g.side: 0 for g in grasps},
                              contact_points={g.side: [] for g in grasps}, push=None, timings=timings, n_steps=0,
                              **base)
        rec = _Recorder(cid, obj, hands, _steps(cfg.grip_sample_time, cfg.time_step))
        held = _hold_phases(cid, obj, hands, targets, cfg, rec)
        at_limit = held["at_limit"]
        n, stopped, window = _lift_phases(cid, hands, goals, cfg, obj, plane, rec)
        steps = held["steps"] + n
        pos1, orn1 = scene.object_pose(cid, obj)
        rise = float(pos1[2] - pos0[2])
        tilt, yaw = scene.tilt_from_vertical_deg(orn0, orn1), scene.yaw_deg(orn0, orn1)
        dropped = not _held(cid, obj, hands, plane)
        loads = {"released": held["loads"], "held": _loads(cid, obj, hands)}
        cps = {h.side: scene.contacts_with(cid, obj, h.body) for h in hands}
        outcome_ = outcome(rise, tilt, dropped, cfg.max_tilt_deg, cfg.success_height)
        push = None
        if cfg.push_test and outcome_ == "lifted":
            push, n_push = _push_test(cid, obj, hands, plane, asset.mass, cfg)
            steps += n_push
        t3 = time.perf_counter()
        if render_path is not None:     # the same camera, following the object to its end pose
            frames.append((f"after the lift: {outcome_}, rose {100 * rise:.1f} cm, tilt {tilt:.1f} deg",
                           render_rgb(cid, pos1, cfg.render_size, dist)))
            save_strip(frames, render_path)
        t4 = time.perf_counter()
    samples = np.asarray(rec.samples, float)
    hold = samples[-window:] if window else np.zeros(0)
    timings = {"prepare_s": t1 - t0, "setup_s": t2 - t1, "sim_s": t3 - t2, "render_s": t4 - t3,
               "total_s": time.perf_counter() - t0}
    return LiftResult(outcome_ == "lifted", outcome_, rise, tilt_deg=tilt, yaw_deg=yaw, dropped=dropped,
                      grip_peak_over_weight=float(samples.max() / weight) if len(samples) else 0.0,
                      grip_hold_over_weight=float(hold.mean() / weight) if len(hold) else None,
                      release_slip=held["slip"], release_turn_deg=held["turn"],
                      n_contacts={s: int(len(c)) for s, c in cps.items()},
                      contact_points={s: c.tolist() for s, c in cps.items()}, push=push, timings=timings,
                      n_steps=steps, render_path=str(render_path) if render_path is not None else None,
                      stopped_early=stopped, joints_at_limit=at_limit, link_loads=loads,
                      press_over_weight=scene.summed_load(loads["released"], scene.LOAD_DOWN) / weight,
                      held_support_over_weight=scene.summed_load(loads["held"], scene.LOAD_FZ) / weight, **base)
