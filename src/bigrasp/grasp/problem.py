"""Inputs of the grasp optimiser: the object surface, one hand's targets, and the configuration."""
from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np
import torch
import trimesh

from bigrasp.configs import require_positive, require_unit
from bigrasp.errors import InputError
from bigrasp.grasp.autograsp import AutograspConfig
from bigrasp.grasp.langevin import LangevinConfig
from bigrasp.grasp.geometry import neighbour_table
from bigrasp.grasp.hand_terms import HandGeometry, SurfaceTensors, hand_geometry
from bigrasp.hands.model import build_hand


@dataclass
class GraspEnergyWeights:
    """Weights of the energy terms (metres and radians; see ``bigrasp.grasp.energy``)."""

    attraction: float = 1.0
    pad: float = 1.0               # fingertip pads toward their nearest target, relative to attraction
    repulsion: float = 1.0
    penetration: float = 10.0
    self_penetration: float = 5.0
    joint_limits: float = 5.0
    pad_opposition: float = 0.0    # thumb pad facing the finger pads (energy.pad_opposition_energy); 0 = off
    palm: float = 0.0              # palm candidates toward their nearest target (energy.palm_energy); 0 = off
    pinch: float = 0.0             # thumb to the first target, index and middle to the others (energy.pinch_energy)
    closing: float = 0.5           # closing phase only: fingers curled until blocked (energy.closing_energy)
    force_closure: float = 0.0     # unit inward forces at the touching candidates balance (energy.force_closure_energy)
    contact: float = 0.0           # thumb pad and two finger pads on the surface (energy.contact_energy), per metre
    inter_hand: float = 10.0       # bimanual only
    balance: float = 0.5           # bimanual only: contact midpoint off the gravity line (Eq. 7)
    opposition: float = 0.01       # bimanual only: palms facing each other

    def validate(self) -> None:
        require_positive(self, "grasp.study.opt.weights", tuple(f.name for f in fields(self)), allow_zero=True)


@dataclass
class GraspOptConfig:
    """ContactGrasp-style optimiser settings. The paper gives no numbers; these fit the 5 s / 10 s budgets."""

    n_init: int = 64
    steps: int = 150
    close_steps: int = 0           # then joint-only steps with the closing term (GraspIt!'s autograsp); 0 = none
    lr: float = 0.004              # Adam step for the base translation (m)
    lr_rotation: float = 0.03      # for the 6-D rotation parameters
    lr_joints: float = 0.05        # rad
    seed: int = 0
    squeeze: float = 0.002         # targets pushed this far (m) into the object so pads press on it
    weights: GraspEnergyWeights = field(default_factory=GraspEnergyWeights)
    n_surface: int = 512           # surface samples when a mesh is given
    contact_radius: float = 0.02   # surface farther than this from every target is "non-contact"
    repulsion_margin: float = 0.005  # candidates kept this far from non-contact surface
    contact_tol: float = 0.004     # candidates this close to the surface are reported as contacts
    init_flex: float = 0.1
    init_distance: tuple[float, float] = (0.02, 0.05)
    init_cone_deg: float = 25.0
    # share of the seeds approaching from above (init.initial_poses). The grasp study's 0.25 on the
    # validation split (optimiser seeds 0-3, docs/grasp_synthesis.md): ours lifted 71/96 against
    # 78/96, single-handed 29/96 against 30/96: off (the pinch family approaches from above anyway)
    init_top_fraction: float = 0.0
    # share of the seeds laying the palm across the target region's long axis (init.bar_rotations)
    init_bar_fraction: float = 0.0
    # every seed rolled so that the thumb faces the first target and the index and middle fingers
    # the others (init.pinch_rotations): the pinch family's seeds (pinch.pinch_opt)
    init_pinch_roll: bool = False
    capsule_samples: int = 4
    top_k: int = 4                 # grasps returned by the *_candidates functions
    # of those, this many are the best of the seeds from above (with init_top_fraction > 0), the
    # rest the best of the others; 0 = the top_k lowest energies over all seeds
    top_k_from_above: int = 0
    # and this many the best of the seeds across the region's long axis (with init_bar_fraction > 0)
    top_k_bar: int = 0
    nn_refresh_every: int = 5      # steps between full nearest-point searches
    # the object stands on a plane at its lowest surface sample (the lift test's ground): hand
    # collision spheres reaching below it count as penetration (``hand_terms``). Off: the optimiser
    # knows no table, as ContactGrasp; the grasp study turns it on.
    support_plane: bool = False
    threads: int = 1               # torch threads while optimising (restored afterwards)
    # penetration, contact and normals against the object's mesh itself (``mesh_distance``), where
    # the object is given as a mesh (or points, normals, mesh): exact on thin parts that sparse
    # samples miss. Queries farther than ``exact_band`` (m) keep the sampled distance.
    exact_distance: bool = False
    exact_spacing: float = 0.004   # m between the candidate samples of the exact search (plus every face centroid)
    exact_band: float = 0.02
    # seeds backed off along their palm normal until clear of the object's convex hull (and the
    # table), where the object is given as a mesh (``optimise._clear_of_hull``)
    init_clear_hull: bool = False
    # every finger closed until it touches the object's mesh before the ranking (GraspIt!'s
    # autograsp, ``bigrasp.grasp.autograsp``); needs the exact distance. Off: the optimised angles
    autograsp: AutograspConfig = field(default_factory=lambda: AutograspConfig(enabled=False))
    # the main phase as an annealed Langevin search with a Metropolis test (DexGraspNet's scheme,
    # ``bigrasp.grasp.langevin``); off: Adam's descent
    langevin: LangevinConfig = field(default_factory=LangevinConfig)

    def validate(self) -> None:
        where = "grasp.study.opt"
        require_positive(self, where, ("n_init", "steps", "lr", "lr_rotation", "lr_joints", "n_surface",
                                       "contact_radius", "contact_tol", "capsule_samples", "top_k",
                                       "nn_refresh_every", "exact_spacing", "exact_band", "threads"))
        require_positive(self, where, ("close_steps", "seed", "squeeze", "repulsion_margin", "init_flex",
                                       "init_cone_deg", "top_k_from_above", "top_k_bar"), allow_zero=True)
        require_unit(self, where, ("init_top_fraction", "init_bar_fraction"))
        lo, hi = self.init_distance
        if not 0.0 <= lo <= hi:
            raise ValueError(f"{where}.init_distance must be [near, far] with 0 <= near <= far, got {self.init_distance}")
        self.weights.validate()
        self.autograsp.validate()
        self.langevin.validate()


@dataclass
class ObjectSurface:
    points: np.ndarray    # (N, 3) metres
    normals: np.ndarray   # (N, 3) outward unit normals
    com: np.ndarray       # (3,) centre of mass
    mesh: trimesh.Trimesh | None = None   # the object's mesh, for the exact distance
    _distance: object = None
    _hull_distance: object = None

    def distance(self, cfg: GraspOptConfig):
        """The exact ``MeshDistance`` of ``mesh`` (built once), or None without a mesh or with
        ``cfg.exact_distance`` off."""
        if not cfg.exact_distance or self.mesh is None:
            return None
        if self._distance is None:
            from bigrasp.grasp.mesh_distance import MeshDistance
            self._distance = MeshDistance(self.mesh, spacing=cfg.exact_spacing, seed=cfg.seed)
        return self._distance

    def hull_distance(self):
        """The ``MeshDistance`` of the mesh's convex hull (built once; requires ``mesh``)."""
        if self._hull_distance is None:
            from bigrasp.grasp.mesh_distance import MeshDistance
            self._hull_distance = MeshDistance(self.mesh.convex_hull, spacing=0.01)
        return self._hull_distance


def object_surface(obj, cfg: GraspOptConfig, com=None) -> ObjectSurface:
    """A trimesh mesh (sampled with ``cfg.seed``), a (points, outward normals) pair, or a (points,
    normals, mesh) triple -> ObjectSurface."""
    mesh = None
    if isinstance(obj, trimesh.Trimesh):
        mesh = obj
        pts, faces = trimesh.sample.sample_surface(obj, cfg.n_surface, seed=cfg.seed)
        nrm = obj.face_normals[faces]
        if com is None:
            com = obj.center_mass if obj.is_watertight else obj.centroid
    elif isinstance(obj, ObjectSurface):
        return obj
    else:
        pts, nrm, *rest = obj
        pts, nrm = np.asarray(pts, float), np.asarray(nrm, float)
        mesh = rest[0] if rest else None
    if pts.ndim != 2 or pts.shape[1] != 3 or nrm.shape != pts.shape or len(pts) == 0:
        raise InputError("object", f"expected (N, 3) points and normals, got {pts.shape} and {nrm.shape}")
    nrm = nrm / np.clip(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12, None)
    com = pts.mean(axis=0) if com is None else np.asarray(com, float)
    return ObjectSurface(np.asarray(pts, float), nrm, com, mesh)


def _torque_scale(surface: ObjectSurface) -> float:
    """The object's radius about its centre of mass (m): torques in the force-closure term over it."""
    return float(max(np.linalg.norm(surface.points - surface.com, axis=1).max(), 1e-3))


@dataclass
class HandProblem:
    side: str
    geo: HandGeometry
    targets: np.ndarray         # (K, 3) as given
    targets_t: torch.Tensor     # (K, 3) squeezed into the object
    obj: SurfaceTensors


def non_contact_mask(points: np.ndarray, targets: np.ndarray, radius: float, non_contact=None) -> np.ndarray:
    """(N,) bool: surface samples outside the contact region (ContactGrasp's negative region).

    Default: farther than ``radius`` from every target. With explicit ``non_contact`` points: the
    samples nearer to a non-contact point than to any target."""
    d_t = np.sqrt(((points[:, None] - targets[None]) ** 2).sum(-1)).min(axis=1)
    if non_contact is None:
        return d_t > radius
    nc = np.asarray(non_contact, float).reshape(-1, 3)
    if len(nc) == 0:
        return np.zeros(len(points), dtype=bool)
    return np.sqrt(((points[:, None] - nc[None]) ** 2).sum(-1)).min(axis=1) < d_t


def hand_problem(side: str, targets, surface: ObjectSurface, cfg: GraspOptConfig,
                 non_contact=None) -> HandProblem:
    targets = np.asarray(targets, float)
    if targets.ndim != 2 or targets.shape[1] != 3 or len(targets) == 0:
        raise InputError(f"{side} targets", f"expected (K, 3) contact points, got shape {targets.shape}")
    mask = non_contact_mask(surface.points, targets, cfg.contact_radius, non_contact)
    nearest = np.argmin(((targets[:, None] - surface.points[None]) ** 2).sum(-1), axis=1)
    squeezed = targets - cfg.squeeze * surface.normals[nearest]
    f32 = lambda a: torch.as_tensor(np.asarray(a, float).reshape(-1, 3), dtype=torch.float32)  # noqa: E731
    geo = hand_geometry(build_hand(side), cfg.capsule_samples)
    ground = float(surface.points[:, 2].min()) if cfg.support_plane else None
    obj = SurfaceTensors(f32(surface.points), f32(surface.normals), neighbour_table(surface.points),
                         torch.as_tensor(mask, dtype=torch.float32), ground, surface.distance(cfg),
                         cfg.exact_band, f32(surface.com)[0], _torque_scale(surface))
    return HandProblem(side, geo, targets, f32(squeezed), obj)
