"""The lift test of ``bigrasp.sim.lift`` re-done in MuJoCo: a second opinion from another simulator.

Same protocol, same grip bounds (``bigrasp.sim.grip``), same verdicts; the scene is an MJCF string
built in memory.

1. Scene: a ground plane at z = 0; the object a free body whose frame is the mesh frame (shifted
   by ``shift_z``), one mesh geom per convex hull of the asset (MuJoCo collides the convex hull of
   every mesh, which is what the hulls already are), mass and full inertia tensor set explicitly at
   the asset's centre of mass.
2. Friction: PyBullet multiplies the two bodies' lateral frictions, MuJoCo takes the larger of the
   two geoms' values. To get PyBullet's coefficients every contact is an explicit ``<pair>`` (all
   geoms have contype = conaffinity = 0, so nothing else collides) with friction set to the product:
   hand-object ``hand_friction * object.lateral_friction``, object-ground
   ``ground_friction * object.lateral_friction``, hand-ground ``ground_friction * hand_friction``,
   hand-hand ``hand_friction ** 2``. ``condim`` 3 (sliding friction only: PyBullet's spinning
   friction, the product 0.01 * 0.002 m, is negligible). Pairs use ``solref`` (``CONTACT_TIMECONST``, 1),
   stiffer than MuJoCo's default 0.02 s, closer to PyBullet's nearly rigid contacts. A hand does
   not collide with itself (as PyBullet loads the URDF, without self-collision).
3. Hands: ``bigrasp.hands.model.build_hand(side)`` as bodies nested like the URDF (joint origin
   xyz/rpy = the child body's pose in its parent, hinge about the joint axis, the model's limits,
   capsules per link, the palm box, link masses and principal inertias, joint damping 0.05 as in
   the URDF). The base body's frame is the palm/base link frame at the grasp pose (+ ``shift_z``);
   it carries three slide joints along world x, y, z and three hinges about its own initial axes
   (through the palm frame origin), each with a position actuator bounded by ``arm_force`` (N for
   the slides, N m for the hinges): the "arm". Gains: ``base_kp`` 1e4 N/m (a 1 kg object hanging
   on one hand moves it 1 mm) and ``base_rot_kp`` 500 N m/rad, critically damped (``dampratio`` 1,
   implicit in implicitfast); the hinges carry ``BASE_ARMATURE`` so that the stiff rotational gain
   is stable about the hand's thin axis. Every hand body has ``gravcomp`` 1: the arm and the finger
   motors do not carry the hand's own weight, so the hand stays exactly where the grasp puts it.
4. Fingers: a position actuator per joint, force bounded by +-``grip_limits(...).torque``; its gain
   is ``torque / finger_saturation`` (the motor saturates once the joint lags its target by
   ``finger_saturation`` rad: the grip force then comes from the bounded torque meeting the object,
   as with PyBullet's velocity-level motor), critically damped. Explicit position gains need
   ``kp dt^2 / I`` small; the finger links are light (I ~ 1e-6 kg m^2 at a DIP), so each finger joint
   carries an armature (a motor rotor inertia) of ``4 kp dt^2``. Joints start at the grasp's angles
   ``q``; targets are ``q`` during the settle, then ``closing_targets``.
5. Start penetration (before any step, after ``mj_forward``): the deepest overlap of any hand geom
   with any object geom (``-min dist`` of their contacts, 0 if none) and, separately, with the
   ground. Either deeper than ``max_start_penetration``: ``infeasible``, nothing simulated.
6. Pin (``hold_object_while_closing``): during settle and close the object is held at its start pose
   by a PD wrench in ``xfrc_applied`` (gains scaled by its mass and inertia: natural frequency
   ``pin_omega``, critical damping, plus its weight as feed-forward), bounded by ``pin_force`` (N and
   N m, PyBullet's pin bound); over ``release_time`` the wrench and its bound fade linearly to 0.
   A wrench rather than a weld equality: its strength is exactly the fade factor, it is bounded,
   and switching it off leaves no constraint behind.
7. Lift: the z slide targets rise ``lift_height`` at ``lift_speed`` on average along the same
   half-cosine as the PyBullet test, then hold ``hold_time``.
8. Measures: rise (object COM z, end - start), tilt of the object's vertical axis and yaw about the
   world vertical (``bigrasp.sim.scene.tilt_from_vertical_deg`` / ``yaw_deg``, on xyzw quaternions;
   MuJoCo's are wxyz), dropped (at the end no hand-object contact, or an object-ground contact),
   grip (summed normal force of hand-object contacts, ``mj_contactForce``, every step): peak over the
   run and mean over the last ``grip_hold_window`` of the hold, over the weight. Outcome as in
   ``bigrasp.sim.lift``: dropped, else tilted, else not_lifted, else lifted.

Numerics: ``timestep`` 1 ms (finer than 2 ms so that the pin and the stiff arm gains are stable
with explicit position gains), ``integrator`` implicitfast (actuator and joint damping implicit:
critical damping of light finger links stays stable), elliptic friction cones with ``impratio`` 10
(a friction cone as stiff as the normal direction: a held object does not creep in the grasp).
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from bigrasp.errors import InputError
from bigrasp.grasp.types import HandGrasp
from bigrasp.hands.model import HandModel, build_hand
from bigrasp.sim.grip import GripLimits, closing_targets, grip_limits
from bigrasp.sim.lift import outcome
from bigrasp.sim.scene import tilt_from_vertical_deg, yaw_deg

OUTCOMES = ("lifted", "dropped", "tilted", "not_lifted", "infeasible")
GRAVITY = 9.81
CONTACT_TIMECONST = 0.004     # s, solref[0] of every contact pair (>= 2 time steps)
JOINT_DAMPING = 0.05          # N m s/rad, as in the hand URDF
BASE_ARMATURE = 2e-3          # kg m^2 on the base hinges
SLIDE_AXES = np.eye(3)


@dataclass(frozen=True)
class MujocoLiftParams:
    """The lift test's settings (names as in ``bigrasp.sim.lift.LiftConfig``) and MuJoCo's own."""

    settle_time: float = 0.05
    close_time: float = 0.3
    release_time: float = 0.1
    lift_height: float = 0.15
    lift_speed: float = 0.2
    hold_time: float = 0.4
    fingertip_force: float = 8.0
    abduction_share: float = 0.5
    close_depth: float = 0.005
    limit_margin: float = 0.05
    arm_force: float = 100.0
    hold_object_while_closing: bool = True
    hand_friction: float = 1.0
    ground_friction: float = 0.8
    object_friction: float = 0.8        # cfg.object.lateral_friction
    success_height: float = 0.13
    max_tilt_deg: float = 15.0
    max_start_penetration: float = 0.002
    pin_force: float = 200.0            # N (N m for the turn), the pin's bound before it fades
    grip_hold_window: float = 0.2       # s at the end of the hold that the holding grip averages
    # MuJoCo only
    timestep: float = 0.001
    base_kp: float = 1e4                # N/m
    base_rot_kp: float = 500.0          # N m/rad
    finger_saturation: float = 0.01     # rad of lag at which a finger motor reaches its torque bound
    pin_omega: float = 300.0            # rad/s, natural frequency of the pin

    _FROM_CONFIG = ("settle_time", "close_time", "release_time", "lift_height", "lift_speed", "hold_time",
                    "fingertip_force", "abduction_share", "close_depth", "limit_margin", "arm_force",
                    "hold_object_while_closing", "hand_friction", "ground_friction", "success_height",
                    "max_tilt_deg", "max_start_penetration", "pin_force", "grip_hold_window")

    @classmethod
    def from_config(cls, cfg, **overrides) -> MujocoLiftParams:
        """Read a ``LiftConfig``-like object (attributes it lacks keep their defaults here)."""
        values = {k: getattr(cfg, k) for k in cls._FROM_CONFIG if hasattr(cfg, k)}
        obj = getattr(cfg, "object", None)
        if obj is not None and hasattr(obj, "lateral_friction"):
            values["object_friction"] = obj.lateral_friction
        values.update(overrides)
        names = {f.name for f in fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise InputError("lift", f"unknown MuJoCo lift parameters {sorted(unknown)}")
        out = cls(**{k: (bool(v) if k == "hold_object_while_closing" else float(v)) for k, v in values.items()})
        for k in ("lift_height", "lift_speed", "arm_force", "timestep", "base_kp", "base_rot_kp",
                  "finger_saturation", "pin_omega"):
            if not getattr(out, k) > 0:
                raise InputError("lift", f"{k} must be positive, got {getattr(out, k)}")
        return out


@dataclass
class MujocoLiftResult:
    success: bool
    outcome: str                        # one of OUTCOMES
    rise: float                         # m the object's centre of mass rose
    tilt_deg: float                     # angle of the object's vertical axis, before -> after
    yaw_deg: float                      # turn about the world vertical, before -> after
    dropped: bool
    start_penetration: float            # m, deepest hand-object overlap before any step
    grip_peak_over_weight: float | None     # summed hand-object normal force / (m g): peak
    grip_hold_over_weight: float | None     # ... mean over the end of the hold
    n_steps: int
    sim_s: float                        # wall time of the stepping
    start_ground_penetration: float = 0.0   # m, deepest hand-ground overlap before any step
    build_s: float = 0.0                # wall time of building the model

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class HandLayout:
    """Where one hand lives in the compiled model."""

    side: str
    model: HandModel
    grip: GripLimits
    q: np.ndarray                       # (J,) grasp angles
    targets: np.ndarray                 # (J,) closing targets
    finger_qpos: np.ndarray             # (J,) qpos addresses of the finger joints
    finger_act: np.ndarray              # (J,) actuator ids of the finger joints
    base_act: np.ndarray                # (6,) actuator ids: slides x, y, z then hinges
    geoms: np.ndarray                   # geom ids of the hand


@dataclass
class SceneLayout:
    object_body: int
    object_geoms: np.ndarray
    ground_geom: int
    hands: list[HandLayout]


def _f(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in np.atleast_1d(v))


def _wxyz(xyzw) -> np.ndarray:
    q = np.asarray(xyzw, float).reshape(4)
    return np.array([q[3], q[0], q[1], q[2]]) / np.linalg.norm(q)


def _xyzw(wxyz) -> np.ndarray:
    q = np.asarray(wxyz, float)
    return np.array([q[1], q[2], q[3], q[0]])


def _hull_vertices(asset) -> list[np.ndarray]:
    out = []
    for path in asset.hull_paths:
        path = Path(path)
        if not path.is_file():
            raise InputError(path, "convex hull file not found")
        mesh = trimesh.load(path, force="mesh", process=False)
        v = np.asarray(mesh.vertices, float).reshape(-1, 3)
        if len(v) < 4:
            raise InputError(path, f"convex hull has {len(v)} vertices, needs at least 4")
        out.append(v)
    if not out:
        raise InputError(getattr(asset, "urdf_path", "asset"), "object has no convex hulls")
    return out


def _check_grasps(grasps: list[HandGrasp]) -> None:
    if not grasps:
        raise InputError("grasps", "no hand grasp given")
    sides = [g.side for g in grasps]
    if len(set(sides)) != len(sides):
        raise InputError("grasps", f"one grasp per side expected, got {sides}")


def _hand_xml(g: HandGrasp, model: HandModel, grip: GripLimits, shift_z: float, p: MujocoLiftParams,
              geoms: list[str], actuators: list[str]) -> str:
    """The hand's body tree (one string) and, appended to ``geoms``/``actuators``, its geom names and
    actuator elements."""
    side = g.side
    rot = Rotation.from_quat(np.asarray(g.quaternion, float).reshape(4)).as_matrix()
    pos = np.asarray(g.position, float).reshape(3) + np.array([0.0, 0.0, shift_z])
    links = {lk.name: lk for lk in model.links}
    children: dict[str, list] = {}
    for j in model.joints:
        children.setdefault(j.parent, []).append(j)
    kp = grip.torque / p.finger_saturation
    armature = 4.0 * kp * p.timestep ** 2

    def inertial(name: str) -> str:
        lk = links[name]
        return f'<inertial pos="{_f(lk.com)}" mass="{lk.mass:.9g}" diaginertia="{_f(lk.inertia)}"/>'

    def link_geoms(name: str) -> str:
        out = []
        if name == model.base_link:
            geoms.append(f"{side}_palm_box")
            out.append(f'<geom name="{geoms[-1]}" type="box" pos="{_f(model.palm_box_center)}" '
                       f'size="{_f(model.palm_half_extents)}"/>')
        for k, c in enumerate(c for c in model.capsules if c.link == name):
            geoms.append(f"{name}_cap{k}")
            out.append(f'<geom name="{geoms[-1]}" type="capsule" fromto="{_f(c.p0)} {_f(c.p1)}" '
                       f'size="{c.radius:.9g}"/>')
        return "".join(out)

    index = {j.name: i for i, j in enumerate(model.joints)}

    def subtree(name: str) -> str:
        out = []
        for j in children.get(name, []):
            i = index[j.name]
            quat = _wxyz(Rotation.from_euler("xyz", j.rpy).as_quat())
            out.append(f'<body name="{j.child}" pos="{_f(j.xyz)}" quat="{_f(quat)}" gravcomp="1">'
                       f'{inertial(j.child)}'
                       f'<joint name="{j.name}" type="hinge" axis="{_f(j.axis)}" range="{_f([j.lower, j.upper])}" '
                       f'limited="true" damping="{JOINT_DAMPING}" armature="{armature[i]:.9g}"/>'
                       f'{link_geoms(j.child)}{subtree(j.child)}</body>')
            actuators.append(f'<position name="{j.name}_act" joint="{j.name}" kp="{kp[i]:.9g}" dampratio="1" '
                             f'forcelimited="true" forcerange="{_f([-grip.torque[i], grip.torque[i]])}" '
                             f'ctrllimited="false"/>')
        return "".join(out)

    base = model.base_link
    joints = []
    for k, axis in enumerate(SLIDE_AXES):      # world axes in the base frame: rot^T e_k
        joints.append(f'<joint name="{side}_arm_t{k}" type="slide" axis="{_f(rot.T @ axis)}"/>')
        actuators.append(f'<position name="{side}_arm_t{k}_act" joint="{side}_arm_t{k}" kp="{p.base_kp:.9g}" '
                         f'dampratio="1" forcelimited="true" forcerange="{_f([-p.arm_force, p.arm_force])}"/>')
    for k, axis in enumerate(SLIDE_AXES):
        joints.append(f'<joint name="{side}_arm_r{k}" type="hinge" axis="{_f(axis)}" armature="{BASE_ARMATURE}"/>')
        actuators.append(f'<position name="{side}_arm_r{k}_act" joint="{side}_arm_r{k}" kp="{p.base_rot_kp:.9g}" '
                         f'dampratio="1" forcelimited="true" forcerange="{_f([-p.arm_force, p.arm_force])}"/>')
    quat = _wxyz(g.quaternion)
    return (f'<body name="{base}" pos="{_f(pos)}" quat="{_f(quat)}" gravcomp="1">{inertial(base)}'
            + "".join(joints) + link_geoms(base) + subtree(base) + "</body>")


def scene_xml(asset, grasps: list[HandGrasp], p: MujocoLiftParams, shift_z: float) -> tuple[str, dict]:
    """The MJCF text of the scene and, per side, the hand model, grip and joint targets."""
    _check_grasps(grasps)
    hulls = _hull_vertices(asset)
    mass = float(asset.mass)
    if not mass > 0:
        raise InputError(getattr(asset, "urdf_path", "asset"), f"mass must be positive, got {mass}")
    inertia = np.asarray(asset.inertia, float).reshape(3, 3)
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    meshes = "".join(f'<mesh name="hull{i}" vertex="{_f(v.reshape(-1))}"/>' for i, v in enumerate(hulls))
    obj_geoms = [f"object_hull{i}" for i in range(len(hulls))]
    obj = (f'<body name="object" pos="0 0 {shift_z:.9g}"><freejoint name="object_free"/>'
           f'<inertial pos="{_f(asset.center_of_mass)}" mass="{mass:.9g}" fullinertia="{_f(full)}"/>'
           + "".join(f'<geom name="{n}" type="mesh" mesh="hull{i}"/>' for i, n in enumerate(obj_geoms))
           + "</body>")
    hands_xml, actuators, info, hand_geoms = [], [], {}, {}
    for g in grasps:
        model = build_hand(g.side)
        q = np.asarray(g.joints, float).reshape(-1)
        if len(q) != len(model.joints):
            raise InputError("grasps", f"{g.side} grasp has {len(q)} joint angles, the hand has {len(model.joints)}")
        grip = grip_limits(model, p.fingertip_force, p.abduction_share)
        targets = closing_targets(q, grip, model.lower, model.upper, p.close_depth, p.limit_margin)
        hand_geoms[g.side] = []
        hands_xml.append(_hand_xml(g, model, grip, shift_z, p, hand_geoms[g.side], actuators))
        info[g.side] = {"model": model, "grip": grip, "q": q, "targets": targets, "geoms": hand_geoms[g.side]}
    sol = f'solref="{CONTACT_TIMECONST:.9g} 1"'

    def pair(a: str, b: str, mu: float) -> str:
        return f'<pair geom1="{a}" geom2="{b}" condim="3" friction="{mu:.9g} {mu:.9g} 0 0 0" {sol}/>'

    pairs = []
    all_hand = [n for s in hand_geoms.values() for n in s]
    for h in all_hand:
        pairs.extend(pair(h, o, p.hand_friction * p.object_friction) for o in obj_geoms)
        pairs.append(pair(h, "ground", p.hand_friction * p.ground_friction))
    pairs.extend(pair(o, "ground", p.object_friction * p.ground_friction) for o in obj_geoms)
    sides = list(hand_geoms)
    for i, a in enumerate(sides):
        for b in sides[i + 1:]:
            pairs.extend(pair(x, y, p.hand_friction ** 2) for x in hand_geoms[a] for y in hand_geoms[b])
    xml = f"""<mujoco model="bigrasp_lift">
<compiler angle="radian" autolimits="true"/>
<option timestep="{p.timestep:.9g}" gravity="0 0 {-GRAVITY}" cone="elliptic" impratio="10" integrator="implicitfast"/>
<size memory="64M"/>
<default><geom contype="0" conaffinity="0" friction="1 0 0"/></default>
<asset>{meshes}</asset>
<worldbody>
<geom name="ground" type="plane" size="0 0 1"/>
{obj}
{"".join(hands_xml)}
</worldbody>
<contact>{"".join(pairs)}</contact>
<actuator>{"".join(actuators)}</actuator>
</mujoco>"""
    return xml, info


def build_model(asset, grasps: list[HandGrasp], params: MujocoLiftParams, shift_z: float):
    """Compile the scene: (``mujoco.MjModel``, ``SceneLayout``)."""
    import mujoco
    xml, info = scene_xml(asset, grasps, params, shift_z)
    try:
        m = mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:   # e.g. a degenerate hull
        raise InputError(getattr(asset, "urdf_path", "asset"), f"MuJoCo could not build the scene: {exc}") from exc

    def gid(name: str) -> int:
        return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)

    def aid(name: str) -> int:
        return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

    hands = []
    for g in grasps:
        it, side = info[g.side], g.side
        names = it["model"].joint_names
        qpos = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in names]
        base = [aid(f"{side}_arm_t{k}_act") for k in range(3)] + [aid(f"{side}_arm_r{k}_act") for k in range(3)]
        hands.append(HandLayout(side, it["model"], it["grip"], it["q"], it["targets"], np.array(qpos),
                                np.array([aid(f"{n}_act") for n in names]), np.array(base),
                                np.array([gid(n) for n in it["geoms"]])))
    layout = SceneLayout(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object"),
                         np.array([gid(f"object_hull{i}") for i in range(len(asset.hull_paths))]),
                         gid("ground"), hands)
    return m, layout


class _Contacts:
    """Classify the current contacts: hand-object, object-ground, hand-ground."""

    def __init__(self, m, layout: SceneLayout):
        self.hand = np.zeros(m.ngeom, bool)
        for h in layout.hands:
            self.hand[h.geoms] = True
        self.obj = np.zeros(m.ngeom, bool)
        self.obj[layout.object_geoms] = True
        self.ground = np.zeros(m.ngeom, bool)
        self.ground[layout.ground_geom] = True
        self.f6 = np.zeros(6)

    def masks(self, d):
        g = np.asarray(d.contact.geom[:d.ncon]).reshape(-1, 2)
        a, b = g[:, 0], g[:, 1]
        hand_obj = (self.hand[a] & self.obj[b]) | (self.hand[b] & self.obj[a])
        obj_ground = (self.obj[a] & self.ground[b]) | (self.obj[b] & self.ground[a])
        hand_ground = (self.hand[a] & self.ground[b]) | (self.hand[b] & self.ground[a])
        return hand_obj, obj_ground, hand_ground

    def grip(self, m, d) -> float:
        import mujoco
        hand_obj = self.masks(d)[0]
        total = 0.0
        for i in np.flatnonzero(hand_obj):
            if d.contact.efc_address[i] >= 0:
                mujoco.mj_contactForce(m, d, int(i), self.f6)
                total += self.f6[0]
        return total


def _depth(d, mask: np.ndarray) -> float:
    dist = np.asarray(d.contact.dist[:d.ncon])[mask]
    return float(max(0.0, -dist.min())) if len(dist) else 0.0


class _Pin:
    """A PD wrench holding the object's centre of mass and orientation at their start, scaled by ``s``."""

    def __init__(self, m, d, body: int, p: MujocoLiftParams):
        self.body, self.p = body, p
        self.mass = float(m.body_mass[body])
        self.inertia = np.asarray(m.body_inertia[body], float).copy()
        self.x0 = np.asarray(d.xipos[body], float).copy()
        self.q0 = np.asarray(d.xquat[body], float).copy()
        self.vel = np.zeros(6)

    def apply(self, m, d, s: float) -> None:
        import mujoco
        if s <= 0.0:
            d.xfrc_applied[self.body] = 0.0
            return
        w2, w = self.p.pin_omega ** 2, 2.0 * self.p.pin_omega
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, self.body, self.vel, 0)   # [rot; lin], world
        e = np.asarray(d.xipos[self.body]) - self.x0
        force = self.mass * (-w2 * e - w * self.vel[3:] + np.array([0.0, 0.0, GRAVITY]))
        qerr = np.zeros(4)
        q0inv = np.zeros(4)
        mujoco.mju_negQuat(q0inv, self.q0)
        mujoco.mju_mulQuat(qerr, np.asarray(d.xquat[self.body], float), q0inv)    # R R0^T, world frame
        if qerr[0] < 0:
            qerr = -qerr
        theta = np.zeros(3)
        mujoco.mju_quat2Vel(theta, qerr, 1.0)
        rot = np.asarray(d.ximat[self.body], float).reshape(3, 3)
        inertia_w = rot @ np.diag(self.inertia) @ rot.T
        torque = inertia_w @ (-w2 * theta - w * self.vel[:3])
        d.xfrc_applied[self.body, :3] = s * _clip(force, self.p.pin_force)
        d.xfrc_applied[self.body, 3:] = s * _clip(torque, self.p.pin_force)


def _clip(v: np.ndarray, bound: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v * (bound / n) if n > bound else v


def _steps(seconds: float, dt: float) -> int:
    return max(0, int(round(seconds / dt)))


def _outcome(rise: float, tilt: float, dropped: bool, p: MujocoLiftParams) -> str:
    return outcome(rise, tilt, dropped, p.max_tilt_deg, p.success_height)


def mujoco_lift_test(asset, grasps: list[HandGrasp], cfg, *, shift_z: float) -> MujocoLiftResult:
    """Run the lift test of one (single- or two-hand) grasp in MuJoCo; see the module docstring.

    ``asset`` is a ``bigrasp.sim.object_body.ObjectAsset``; ``cfg`` a ``LiftConfig`` (or a
    ``MujocoLiftParams``); ``shift_z`` the world offset of the mesh frame (``-asset.z_min`` puts the
    object on the ground), added to every grasp position too."""
    import mujoco
    p = cfg if isinstance(cfg, MujocoLiftParams) else MujocoLiftParams.from_config(cfg)
    t0 = time.perf_counter()
    m, layout = build_model(asset, grasps, p, float(shift_z))
    d = mujoco.MjData(m)
    for h in layout.hands:
        d.qpos[h.finger_qpos] = h.q
        d.ctrl[h.finger_act] = h.q
    mujoco.mj_forward(m, d)
    contacts = _Contacts(m, layout)
    hand_obj, _, hand_ground = contacts.masks(d)
    pen, ground_pen = _depth(d, hand_obj), _depth(d, hand_ground)
    t1 = time.perf_counter()
    if max(pen, ground_pen) > p.max_start_penetration:
        return MujocoLiftResult(False, "infeasible", 0.0, 0.0, 0.0, False, pen, None, None, 0, 0.0,
                                ground_pen, t1 - t0)
    body = layout.object_body
    com0, quat0 = np.asarray(d.xipos[body], float).copy(), _xyzw(d.xquat[body])
    pin = _Pin(m, d, body, p) if p.hold_object_while_closing else None
    dt = m.opt.timestep
    grips: list[float] = []
    z_slides = [h.base_act[2] for h in layout.hands]

    def run(n: int, before=None) -> None:
        for i in range(n):
            if before is not None:
                before(i)
            mujoco.mj_step(m, d)
            grips.append(contacts.grip(m, d))

    def hold_pin(_i) -> None:
        pin.apply(m, d, 1.0)

    run(_steps(p.settle_time, dt), hold_pin if pin else None)
    for h in layout.hands:
        d.ctrl[h.finger_act] = h.targets
    run(_steps(p.close_time, dt), hold_pin if pin else None)
    if pin is not None:
        n_rel = _steps(p.release_time, dt)
        run(n_rel, lambda i: pin.apply(m, d, 1.0 - (i + 1) / n_rel))
        d.xfrc_applied[body] = 0.0
    n_lift = max(1, _steps(p.lift_height / p.lift_speed, dt))

    def rise_hands(i: int) -> None:
        d.ctrl[z_slides] = p.lift_height * 0.5 * (1.0 - np.cos(np.pi * (i + 1) / n_lift))   # as lift.py: half-cosine

    run(n_lift, rise_hands)
    n_hold = _steps(p.hold_time, dt)
    run(n_hold)
    t2 = time.perf_counter()
    com1, quat1 = np.asarray(d.xipos[body], float), _xyzw(d.xquat[body])
    rise = float(com1[2] - com0[2])
    tilt, yaw = tilt_from_vertical_deg(quat0, quat1), yaw_deg(quat0, quat1)
    hand_obj, obj_ground, _ = contacts.masks(d)
    dropped = bool(not hand_obj.any() or obj_ground.any())
    outcome = _outcome(rise, tilt, dropped, p)
    weight = float(asset.mass) * GRAVITY
    g = np.asarray(grips, float)
    window = min(n_hold, max(1, _steps(p.grip_hold_window, dt)))
    hold = g[-window:] if n_hold else np.zeros(0)
    return MujocoLiftResult(outcome == "lifted", outcome, rise, tilt, yaw, dropped, pen,
                            float(g.max() / weight) if len(g) else 0.0,
                            float(hold.mean() / weight) if len(hold) else None,
                            len(g), t2 - t1, ground_pen, t1 - t0)
