"""PyBullet scene pieces for the lift test: a DIRECT client, the ground, floating constrained hands."""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from bigrasp.errors import InputError


@contextmanager
def direct_client(time_step: float, solver_iterations: int, gravity: float = -9.81):
    """One DIRECT physics client, always disconnected."""
    cid = p.connect(p.DIRECT)
    try:
        p.setGravity(0.0, 0.0, gravity, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=time_step, numSolverIterations=solver_iterations,
                                    numSubSteps=0, physicsClientId=cid)
        yield cid
    finally:
        p.disconnect(cid)


def add_ground(cid: int, friction: float) -> int:
    shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
    plane = p.createMultiBody(0.0, shape, physicsClientId=cid)
    p.changeDynamics(plane, -1, lateralFriction=friction, physicsClientId=cid)
    return plane


@dataclass
class SimHand:
    side: str
    body: int
    constraint: int
    joints: list[int]           # movable joint indices in URDF order == hand_joint_names(side)
    orientation: np.ndarray     # (4,) xyzw held orientation of the base link frame


def movable_joints(cid: int, body: int) -> list[int]:
    return [j for j in range(p.getNumJoints(body, physicsClientId=cid))
            if p.getJointInfo(body, j, physicsClientId=cid)[2] in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)]


def joint_limits(cid: int, body: int, joints: list[int]) -> tuple[np.ndarray, np.ndarray]:
    info = [p.getJointInfo(body, j, physicsClientId=cid) for j in joints]
    lo = np.array([i[8] for i in info], dtype=float)
    hi = np.array([i[9] for i in info], dtype=float)
    bad = lo > hi  # URDF without limits: PyBullet reports lower 0 > upper -1
    lo[bad], hi[bad] = -np.inf, np.inf
    return lo, hi


def _base_offset(cid: int, body: int):
    """Base link frame -> PyBullet base (inertial) frame transform."""
    info = p.getDynamicsInfo(body, -1, physicsClientId=cid)
    return info[3], info[4]


def place_base(cid: int, body: int, position, quaternion) -> None:
    """Put the base *link frame* (not the centre of mass) at ``position``/``quaternion``."""
    ipos, iorn = _base_offset(cid, body)
    pos, orn = p.multiplyTransforms(list(position), list(quaternion), ipos, iorn)
    p.resetBasePositionAndOrientation(body, pos, orn, physicsClientId=cid)


def load_hand(cid: int, side: str, urdf: Path, position, quaternion, n_joints: int,
              friction: float) -> SimHand:
    """A floating hand whose base link frame is held at a world pose by a fixed constraint."""
    if not Path(urdf).is_file():
        raise InputError(urdf, f"hand URDF for side {side!r} not found")
    body = p.loadURDF(str(urdf), useFixedBase=False, physicsClientId=cid)
    joints = movable_joints(cid, body)
    if len(joints) != n_joints:
        raise InputError(urdf, f"{len(joints)} movable joints but the grasp has {n_joints} angles")
    for link in range(-1, p.getNumJoints(body, physicsClientId=cid)):
        p.changeDynamics(body, link, lateralFriction=friction, spinningFriction=0.01,
                         physicsClientId=cid)
    place_base(cid, body, position, quaternion)
    ipos, iorn = _base_offset(cid, body)
    pf_pos, pf_orn = p.invertTransform(ipos, iorn)  # link origin in the inertial frame
    con = p.createConstraint(body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], pf_pos, list(position),
                             parentFrameOrientation=pf_orn, childFrameOrientation=list(quaternion),
                             physicsClientId=cid)
    return SimHand(side, body, con, joints, np.asarray(quaternion, dtype=float))


def set_hand_joints(cid: int, hand: SimHand, q: np.ndarray) -> None:
    for j, a in zip(hand.joints, q):
        p.resetJointState(hand.body, j, float(a), physicsClientId=cid)


def drive_hand_joints(cid: int, hand: SimHand, q: np.ndarray, force) -> None:
    """Position control toward ``q`` with each joint's motor bounded by ``force`` (a scalar or (J,))."""
    forces = np.broadcast_to(np.asarray(force, dtype=float), (len(hand.joints),))
    p.setJointMotorControlArray(hand.body, hand.joints, p.POSITION_CONTROL, targetPositions=list(map(float, q)),
                                forces=list(map(float, forces)), physicsClientId=cid)


def move_hand(cid: int, hand: SimHand, position, max_force: float) -> None:
    p.changeConstraint(hand.constraint, jointChildPivot=list(map(float, position)),
                       jointChildFrameOrientation=list(hand.orientation), maxForce=max_force,
                       physicsClientId=cid)


def object_pose(cid: int, body: int) -> tuple[np.ndarray, np.ndarray]:
    pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=cid)
    return np.asarray(pos), np.asarray(orn)


def rotation_angle_deg(q0, q1) -> float:
    """Angle of the relative rotation between two xyzw quaternions."""
    d = abs(float(np.dot(np.asarray(q0) / np.linalg.norm(q0), np.asarray(q1) / np.linalg.norm(q1))))
    return float(np.degrees(2.0 * np.arccos(min(1.0, d))))


def _matrix(q) -> np.ndarray:
    from scipy.spatial.transform import Rotation
    return Rotation.from_quat(np.asarray(q, float) / np.linalg.norm(q)).as_matrix()


def tilt_from_vertical_deg(q0, q1) -> float:
    """The paper's "tilts": the angle between the object's vertical axis (the world z axis carried in
    the object's frame) before (xyzw ``q0``) and after (``q1``); a turn about the vertical is not a tilt."""
    z0, z1 = _matrix(q0)[2], _matrix(q1)[2]          # world z in the object's frame: rows of R
    return float(np.degrees(np.arccos(np.clip(float(z0 @ z1), -1.0, 1.0))))


def yaw_deg(q0, q1) -> float:
    """The turn about the world vertical between two xyzw orientations: the twist about z of the
    relative rotation R1 R0^T (swing-twist decomposition), in (-180, 180]."""
    from scipy.spatial.transform import Rotation
    rel = Rotation.from_matrix(_matrix(q1) @ _matrix(q0).T).as_quat()      # xyzw
    return float(np.degrees(2.0 * np.arctan2(rel[2], rel[3])) + 180.0) % 360.0 - 180.0 if \
        abs(rel[2]) + abs(rel[3]) > 1e-12 else 180.0


def contacts_with(cid: int, obj: int, other: int) -> np.ndarray:
    """Contact points (n, 3) on the object with ``other``."""
    cps = p.getContactPoints(bodyA=obj, bodyB=other, physicsClientId=cid)
    return np.array([c[5] for c in cps], dtype=float).reshape(-1, 3)


def link_name(cid: int, body: int, link: int) -> str:
    """The name of ``body``'s link ``link`` (its base link's own name for -1)."""
    if link < 0:
        return p.getBodyInfo(body, physicsClientId=cid)[0].decode()
    return p.getJointInfo(body, link, physicsClientId=cid)[12].decode()


LOAD_FZ, LOAD_DOWN = 2, 4     # columns of a ``link_loads`` row: vertical force, downward press


def link_loads(cid: int, obj: int, body: int) -> dict[str, list[float]]:
    """What each link of ``body`` does to the object ``obj`` at the last step: link name (the base
    link's own name for the base) -> [fx, fy, fz, fn, fdown]: the summed contact force on the object
    (normal and friction, world frame, N), the summed normal force (N) and the summed downward part
    of the normal forces (N, >= 0: the link pressing the object toward the ground)."""
    out: dict[str, np.ndarray] = {}
    for c in p.getContactPoints(bodyA=obj, bodyB=body, physicsClientId=cid):
        name = link_name(cid, body, c[4])
        normal = c[9] * np.asarray(c[7])          # the normal on B points toward A: pushes the object
        force = normal + c[10] * np.asarray(c[11]) + c[12] * np.asarray(c[13])    # and its friction
        acc = out.setdefault(name, np.zeros(5))
        acc[:3] += force
        acc[3] += c[9]
        acc[4] += max(0.0, -float(normal[2]))
    return {k: [float(x) for x in v] for k, v in out.items()}


def summed_load(loads: dict[str, dict[str, list[float]]], column: int) -> float:
    """One column of ``link_loads`` summed over every link of every hand (side -> link -> row):
    ``LOAD_FZ`` the vertical force the hands put on the object (N, up positive), ``LOAD_DOWN``
    their downward press."""
    return float(sum(v[column] for per_link in loads.values() for v in per_link.values()))
