"""An open anthropomorphic hand (20 DoF, human-sized) described as plain data.

The paper (Sec. 3.5, 4.4) uses MANO in GraspIt!; neither is a dependency, so this module generates
a MANO-like hand from anthropometric tables instead:
four fingers with MCP abduction + flexion, PIP and DIP (4 DoF each) and an opposable thumb with a
2-DoF CMC, MCP and IP (4 DoF), 20 revolute joints in all.

Frames (right hand): the palm (base) link origin is the wrist centre; +x points to the fingers,
+z is the palm normal (volar side), so +y = z x x points to the little finger and the thumb sits
at -y. The left hand is the mirror image across the palm's sagittal (x-z) plane: every geometric
quantity is reflected by M = diag(1, -1, 1), joint-origin rotations become M R M and joint axes
-M a, so that a positive angle still means flexion/abduction of the same anatomical sense and
all frames stay right-handed. Its thumb therefore sits at +y.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial.transform import Rotation

from bigrasp.errors import InputError

SIDES = ("right", "left")
FINGERS = ("index", "middle", "ring", "little")
TISSUE_DENSITY = 1100.0  # kg/m^3, soft tissue + bone average
MIRROR = np.diag([1.0, -1.0, 1.0])

# Joint-centre segment lengths as fractions of hand length (Buchholz, Armstrong & Goldstein 1992).
_SEGMENT_FRACTIONS = {
    "index": (0.245, 0.143, 0.097), "middle": (0.266, 0.170, 0.108),
    "ring": (0.244, 0.165, 0.107), "little": (0.204, 0.117, 0.093),
    "thumb": (0.251, 0.196, 0.158),  # metacarpal, proximal, distal
}
_RADII = {  # capsule radius per segment (metres): half a typical phalanx breadth/depth
    "index": (0.0095, 0.0085, 0.0078), "middle": (0.0097, 0.0087, 0.0080),
    "ring": (0.0092, 0.0083, 0.0076), "little": (0.0082, 0.0075, 0.0070),
    "thumb": (0.0110, 0.0100, 0.0092),
}
# MCP centres in the palm frame (right hand); the middle finger reaches farthest.
_MCP_XY = {"index": (0.088, -0.030), "middle": (0.090, -0.010),
           "ring": (0.086, 0.010), "little": (0.079, 0.030)}
_FINGER_LIMITS = ((-0.35, 0.35), (-0.2, 1.6), (0.0, 1.75), (0.0, 1.4))  # abd, mcp, pip, dip
_THUMB_LIMITS = ((-0.5, 0.9), (-0.3, 1.0), (-0.1, 1.0), (-0.2, 1.4))    # cmc abd, cmc flex, mcp, ip


@dataclass(frozen=True)
class HandDimensions:
    """Overall human dimensions (metres); defaults are a 50th-percentile adult male."""

    hand_length: float = 0.19
    palm_length: float = 0.09
    palm_width: float = 0.08
    palm_thickness: float = 0.025


@dataclass
class Link:
    name: str
    mass: float
    com: np.ndarray       # (3,) centre of mass in the link frame
    inertia: np.ndarray   # (3,) principal moments about the COM, axes = link axes


@dataclass
class Joint:
    name: str
    parent: str
    child: str
    xyz: np.ndarray       # (3,) origin in the parent link frame
    rpy: np.ndarray       # (3,) URDF fixed-axis roll-pitch-yaw of the origin
    axis: np.ndarray      # (3,) unit rotation axis in the child (joint) frame
    lower: float
    upper: float

    @property
    def rotation(self) -> np.ndarray:
        return Rotation.from_euler("xyz", self.rpy).as_matrix()


@dataclass
class Capsule:
    link: str
    p0: np.ndarray        # (3,) segment start in the link frame
    p1: np.ndarray        # (3,) segment end
    radius: float
    chain: str            # "palm", "thumb" or a finger name: capsules on one chain never self-collide


@dataclass
class ContactCandidate:
    name: str
    link: str
    offset: np.ndarray    # (3,) point on the skin in the link frame
    normal: np.ndarray    # (3,) outward skin normal in the link frame


@dataclass
class HandModel:
    side: str
    base_link: str
    links: list[Link]
    joints: list[Joint]   # topological order == hand_joint_names(side)
    capsules: list[Capsule]
    palm_half_extents: np.ndarray   # (3,) palm box
    palm_box_center: np.ndarray     # (3,) in the base frame
    palm_spheres: np.ndarray        # (S, 3) sphere centres filling the palm box (base frame)
    palm_sphere_radius: float
    contact_candidates: list[ContactCandidate]
    palm_normal: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    dims: HandDimensions = field(default_factory=HandDimensions)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def lower(self) -> np.ndarray:
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        return np.array([j.upper for j in self.joints])


def _capsule_link(name: str, length: float, radius: float) -> Link:
    """Mass and principal inertia of a capsule along +x from 0 to ``length`` (cylinder + two half-spheres)."""
    cyl = np.pi * radius**2 * length * TISSUE_DENSITY
    sph = 4.0 / 3.0 * np.pi * radius**3 * TISSUE_DENSITY
    mass = cyl + sph
    ixx = 0.5 * cyl * radius**2 + 0.4 * sph * radius**2
    iyy = cyl * (3 * radius**2 + length**2) / 12.0 + sph * (0.4 * radius**2 + length**2 / 4.0)
    return Link(name, mass, np.array([length / 2, 0.0, 0.0]), np.array([ixx, iyy, iyy]))


def _virtual_link(name: str) -> Link:
    return Link(name, 1e-3, np.zeros(3), np.full(3, 1e-8))


def _chain(side: str, chain: str, origin: np.ndarray, rot: np.ndarray, lengths, radii, limits,
           joint_names, link_names) -> tuple[list[Link], list[Joint], list[Capsule], list]:
    """One finger/thumb: a virtual abduction link then three capsule segments along local +x.

    Flexion rotates about -y so that +x curls toward the pad side (+z); abduction is about +z.
    """
    rpy = Rotation.from_matrix(rot).as_euler("xyz")
    base, virtual = f"{side}_palm", f"{side}_{link_names[0]}"
    segs = [f"{side}_{n}" for n in link_names[1:]]
    links = [_virtual_link(virtual)] + [_capsule_link(s, L, r) for s, L, r in zip(segs, lengths, radii)]
    y_neg, z_pos = np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    parents = [base, virtual] + segs[:-1]
    children = [virtual] + segs
    xyzs = [origin, np.zeros(3), np.array([lengths[0], 0, 0]), np.array([lengths[1], 0, 0])]
    rpys = [rpy] + [np.zeros(3)] * 3
    axes = [z_pos, y_neg, y_neg, y_neg]
    joints = [Joint(f"{side}_{jn}", p, c, np.asarray(x, float), np.asarray(e, float), a, lo, hi)
              for jn, p, c, x, e, a, (lo, hi) in zip(joint_names, parents, children, xyzs, rpys, axes, limits)]
    caps, cands = [], []
    for i, (s, L, r) in enumerate(zip(segs, lengths, radii)):
        end = L - r if i == 2 else L  # the distal capsule's cap ends at the fingertip
        caps.append(Capsule(s, np.zeros(3), np.array([end, 0, 0]), r, chain))
        at = 0.6 * L if i == 2 else 0.5 * L
        cands.append(ContactCandidate(f"{s}_pad", s, np.array([at, 0.0, r]), z_pos.copy()))
    return links, joints, caps, cands


def _thumb_rotation() -> np.ndarray:
    """Rest orientation of the thumb's CMC frame (right hand): metacarpal distal-radial, nearly in the
    palm plane; pad facing the ulnar-volar side, so that flexion about -y brings it across the palm
    (opposition) and CMC abduction (about the pad normal) lifts it out of the palm plane."""
    x = np.array([0.75, -0.65, 0.05])  # close to the palm plane: the hand can lie flat
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.65, 0.76])
    z -= z.dot(x) * x
    z /= np.linalg.norm(z)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _palm_parts(side: str, dims: HandDimensions):
    half = np.array([dims.palm_length, dims.palm_width, dims.palm_thickness]) / 2.0
    center = np.array([half[0], 0.0, 0.0])
    r = half[2]
    xs = np.linspace(r, dims.palm_length - r, 5)
    ys = np.linspace(-half[1] + r, half[1] - r, 4)
    spheres = np.array([[x, y, 0.0] for x in xs for y in ys])
    m = TISSUE_DENSITY * np.prod(2 * half)
    inertia = m / 12.0 * np.array([(2 * half[1])**2 + (2 * half[2])**2, (2 * half[0])**2 + (2 * half[2])**2,
                                   (2 * half[0])**2 + (2 * half[1])**2])
    link = Link(f"{side}_palm", m, center.copy(), inertia)
    cands = [ContactCandidate(f"{side}_palm_{i}", f"{side}_palm", np.array([x, y, half[2]]), np.array([0, 0, 1.0]))
             for i, (x, y) in enumerate([(0.03, -0.02), (0.03, 0.02), (0.055, 0.0), (0.075, -0.02), (0.075, 0.02)])]
    return link, half, center, spheres, r, cands


def _build_right(dims: HandDimensions) -> HandModel:
    palm, half, center, spheres, r_sph, cands = _palm_parts("right", dims)
    links, joints, caps = [palm], [], []
    for f in FINGERS:
        x, y = _MCP_XY[f]
        lengths = [dims.hand_length * k for k in _SEGMENT_FRACTIONS[f]]
        out = _chain("right", f, np.array([x, y, 0.0]), np.eye(3), lengths, _RADII[f], _FINGER_LIMITS,
                     [f"{f}_mcp_abd", f"{f}_mcp", f"{f}_pip", f"{f}_dip"],
                     [f"{f}_knuckle", f"{f}_proximal", f"{f}_middle", f"{f}_distal"])
        for acc, new in zip((links, joints, caps, cands), out):
            acc.extend(new)
    lengths = [dims.hand_length * k for k in _SEGMENT_FRACTIONS["thumb"]]
    out = _chain("right", "thumb", np.array([0.018, -0.022, 0.0]), _thumb_rotation(), lengths,
                 _RADII["thumb"], _THUMB_LIMITS, ["thumb_cmc_abd", "thumb_cmc", "thumb_mcp", "thumb_ip"],
                 ["thumb_trapezium", "thumb_metacarpal", "thumb_proximal", "thumb_distal"])
    for acc, new in zip((links, joints, caps, cands), out):
        acc.extend(new)
    return HandModel("right", "right_palm", links, joints, caps, half, center, spheres, r_sph, cands, dims=dims)


def _rename(name: str) -> str:
    return "left_" + name[len("right_"):] if name.startswith("right_") else name


def mirror_hand(right: HandModel) -> HandModel:
    """The left hand: reflect the right hand across its palm's x-z plane (see the module docstring)."""
    M = MIRROR
    joints = [replace(j, name=_rename(j.name), parent=_rename(j.parent), child=_rename(j.child), xyz=M @ j.xyz,
                      rpy=Rotation.from_matrix(M @ j.rotation @ M).as_euler("xyz"), axis=-(M @ j.axis))
              for j in right.joints]
    links = [replace(lk, name=_rename(lk.name), com=M @ lk.com) for lk in right.links]
    caps = [replace(c, link=_rename(c.link), p0=M @ c.p0, p1=M @ c.p1) for c in right.capsules]
    cands = [replace(c, name=_rename(c.name), link=_rename(c.link), offset=M @ c.offset, normal=M @ c.normal)
             for c in right.contact_candidates]
    return replace(right, side="left", base_link="left_palm", links=links, joints=joints, capsules=caps,
                   palm_box_center=M @ right.palm_box_center, palm_spheres=right.palm_spheres @ M,
                   contact_candidates=cands, palm_normal=M @ right.palm_normal)


def build_hand(side: str, dims: HandDimensions | None = None) -> HandModel:
    """The right hand or its mirrored left twin (20 revolute DoF)."""
    if side not in SIDES:
        raise InputError("side", f"expected 'right' or 'left', got {side!r}")
    right = _build_right(dims or HandDimensions())
    return right if side == "right" else mirror_hand(right)


def hand_joint_names(side: str) -> list[str]:
    """Joint names in the order used by ``HandGrasp.joints`` and the FK."""
    return build_hand(side).joint_names


def flexion_mask(model: HandModel) -> np.ndarray:
    """(J,) True for flexion joints (everything except the MCP/CMC abduction joints)."""
    return np.array([not j.name.endswith("_abd") for j in model.joints])


def squeeze_joints(model: HandModel, joints: np.ndarray, amount: float) -> np.ndarray:
    """Joint targets that close every flexion joint by ``amount`` rad more, clipped to limits.

    Simulation uses these as position-control targets so that the fingers press on the object."""
    out = np.asarray(joints, float) + amount * flexion_mask(model)
    return np.clip(out, model.lower, model.upper)
