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


def drive_hand_joints(cid: int, hand: SimHand, q: np.ndarray, force: float) -> None:
    p.setJointMotorControlArray(hand.body, hand.joints, p.POSITION_CONTROL, targetPositions=list(map(float, q)),
                                forces=[force] * len(hand.joints), physicsClientId=cid)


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


def contacts_with(cid: int, obj: int, other: int) -> np.ndarray:
    """Contact points (n, 3) on the object with ``other``."""
    cps = p.getContactPoints(bodyA=obj, bodyB=other, physicsClientId=cid)
    return np.array([c[5] for c in cps], dtype=float).reshape(-1, 3)
