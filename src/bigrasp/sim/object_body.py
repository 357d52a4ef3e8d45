"""The grasped object as a PyBullet body: convex decomposition (cached), mass and inertia.

The collision shape is a convex decomposition, by ``pybullet.vhacd`` (``decomposition="vhacd"``) or
CoACD (``"coacd"``), cached under a folder keyed by the mesh file's content hash, the method and its
parameters, so each mesh is decomposed once per method and setting. If the decomposition fails (or
yields nothing) the mesh's convex hull is used instead, and that is logged as a warning.
Which method keeps thin parts (handle loops, walls) and at what cost: ``docs/collision_shapes.md``.
Mass is the real mass when given (e.g. the YCB table of ``SOURCES.md``), else ``density`` times the
solid volume of the decomposition; the inertia tensor comes from the decomposition at that mass.
The URDF link frame is the mesh frame; its inertial frame sits at the centre of mass.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import shutil
import signal
import threading
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import trimesh

from bigrasp.configs import require_positive
from bigrasp.errors import InputError
from bigrasp.file_lock import locked

log = logging.getLogger(__name__)

DECOMPOSITIONS = ("vhacd", "coacd")
COACD_PREPROCESS = ("auto", "on", "off")


@dataclass
class ObjectBodyConfig:
    # "coacd" | "vhacd"; only the chosen method's fields below are used. CoACD keeps handle loops open
    # and adds a fraction of VHACD's volume (docs/collision_shapes.md)
    decomposition: str = "coacd"
    vhacd_resolution: int = 50_000      # voxels; small for speed
    vhacd_max_vertices: int = 32        # per convex hull
    vhacd_concavity: float = 0.0025
    coacd_threshold: float = 0.05       # CoACD's concavity threshold (its default 0.05); smaller keeps finer parts
    coacd_max_hulls: int = -1           # -1: no limit (CoACD merges hulls down to this count otherwise)
    coacd_preprocess: str = "off"       # CoACD's manifold remeshing of the input: "off" | "auto" (when not
    #                                     manifold) | "on"; at its resolution 50 it is slow and coarse on scans
    coacd_preprocess_resolution: int = 50   # voxels along the longest side of that remeshing
    coacd_mcts_iterations: int = 60     # CoACD's cut search (its defaults 150 and 3): half the time for
    coacd_mcts_depth: int = 2           # as close a fit on the meshes measured
    coacd_seed: int = 0                 # CoACD's random seed: the same mesh and seed give the same hulls
    density: float = 500.0              # kg/m^3 of the solid volume, used when no mass is given
    lateral_friction: float = 0.8
    spinning_friction: float = 0.002
    rolling_friction: float = 0.0
    cache_dir: str = field(default_factory=lambda: os.environ.get(
        "BIGRASP_VHACD_CACHE", str(Path.home() / ".cache" / "bigrasp" / "vhacd")))

    def validate(self) -> None:
        """Values the decomposition cannot run with, caught where the config is read."""
        if self.decomposition not in DECOMPOSITIONS:
            raise ValueError(f"object.decomposition must be one of {', '.join(DECOMPOSITIONS)}, "
                             f"got {self.decomposition!r}")
        if self.coacd_preprocess not in COACD_PREPROCESS:
            raise ValueError(f"object.coacd_preprocess must be one of {', '.join(COACD_PREPROCESS)}, "
                             f"got {self.coacd_preprocess!r}")
        if not (self.coacd_max_hulls == -1 or self.coacd_max_hulls > 0):
            raise ValueError(f"object.coacd_max_hulls must be -1 (no limit) or > 0, got {self.coacd_max_hulls}")
        if not 0 < self.coacd_threshold <= 1:
            raise ValueError(f"object.coacd_threshold must be in (0, 1], got {self.coacd_threshold}")
        require_positive(self, "object", ("vhacd_resolution", "vhacd_max_vertices", "vhacd_concavity",
                                          "coacd_preprocess_resolution", "coacd_mcts_iterations",
                                          "coacd_mcts_depth", "density"))
        require_positive(self, "object", ("coacd_seed", "lateral_friction", "spinning_friction",
                                          "rolling_friction"), allow_zero=True)

    def decomposition_key(self) -> dict:
        """The method and its own parameters: what the cached hulls depend on (and nothing else)."""
        if self.decomposition == "coacd":
            return {"method": "coacd", "threshold": self.coacd_threshold, "max_hulls": self.coacd_max_hulls,
                    "preprocess": self.coacd_preprocess,
                    "preprocess_resolution": self.coacd_preprocess_resolution,
                    "mcts_iterations": self.coacd_mcts_iterations, "mcts_depth": self.coacd_mcts_depth,
                    "seed": self.coacd_seed}
        return {"method": "vhacd", "resolution": self.vhacd_resolution, "max_vertices": self.vhacd_max_vertices,
                "concavity": self.vhacd_concavity}


@dataclass
class ObjectAsset:
    urdf_path: Path
    hull_paths: list[Path]
    mass: float                 # kg
    volume: float               # m^3 of the decomposition
    center_of_mass: np.ndarray  # (3,) mesh frame
    inertia: np.ndarray         # (3, 3) about the centre of mass, mesh frame axes
    z_min: float                # lowest collision point in the mesh frame
    method: str                 # "vhacd" | "coacd" | "convex_hull" (the fallback)
    cache_hit: bool


def load_ycb_masses(sources_md: str | Path) -> dict[str, float]:
    """Real masses from the YCB table in ``SOURCES.md``: keys are the table's relative file paths
    (``mug/ycb_025_mug.obj``) and the file stems (``ycb_025_mug``)."""
    path = Path(sources_md)
    if not path.is_file():
        raise InputError(path, "YCB sources table not found")
    masses: dict[str, float] = {}
    row = re.compile(r"^\|\s*([^|]+?\.obj)\s*\|[^|]*\|\s*([0-9.]+)\s*\|")
    for line in path.read_text().splitlines():
        m = row.match(line)
        if m:
            masses[m.group(1)] = masses[Path(m.group(1)).stem] = float(m.group(2))
    return masses


def mass_for_mesh(mesh_path: str | Path, masses: dict[str, float]) -> float | None:
    """The table's mass for a mesh file (matched by stem), or None."""
    return masses.get(Path(mesh_path).stem)


def _cache_folder(mesh_path: Path, cfg: ObjectBodyConfig) -> Path:
    digest = hashlib.sha256(mesh_path.read_bytes())
    digest.update(json.dumps(cfg.decomposition_key(), sort_keys=True).encode())
    return Path(cfg.cache_dir) / digest.hexdigest()[:20]


def _parse_multi_obj(path: Path) -> list[np.ndarray]:
    """Vertex arrays (n_i, 3) of each ``o`` object in a VHACD output OBJ."""
    parts: list[list[list[float]]] = []
    for line in path.read_text().splitlines():
        if line.startswith("o "):
            parts.append([])
        elif line.startswith("v "):
            if not parts:
                parts.append([])
            parts[-1].append([float(x) for x in line.split()[1:4]])
    return [np.asarray(p) for p in parts if len(p) >= 4]


def _run_vhacd(mesh_path: Path, folder: Path, cfg: ObjectBodyConfig) -> list[np.ndarray]:
    import pybullet as p
    out, logf = folder / "vhacd.obj", folder / "vhacd.log"
    client = p.connect(p.DIRECT)
    saved = os.dup(1)
    try:  # VHACD prints progress on the C stdout
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
        p.vhacd(str(mesh_path), str(out), str(logf), resolution=cfg.vhacd_resolution,
                concavity=cfg.vhacd_concavity, maxNumVerticesPerCH=cfg.vhacd_max_vertices,
                physicsClientId=client)
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        p.disconnect(client)
    return _parse_multi_obj(out) if out.is_file() else []


COACD_WORKER: list[str] | None = None   # the child's command line before its arguments; None = this Python
# Signals that stop a process from outside (a job scheduler's SIGTERM, Ctrl-C, a lost terminal, the
# OOM killer's or a user's SIGKILL): a CoACD child ended by one says nothing about the mesh, so no
# fallback shape is built or cached for it. A crash (SIGSEGV, SIGABRT, SIGBUS) is the mesh's.
STOP_SIGNALS = frozenset({signal.SIGINT, signal.SIGHUP, signal.SIGKILL, signal.SIGTERM})


class DecompositionStopped(RuntimeError):
    """The decomposition's child process was stopped from outside (``STOP_SIGNALS``): the caller
    stops too, and the next call decomposes the mesh again."""


def _run_coacd(mesh_path: Path, folder: Path, cfg: ObjectBodyConfig) -> list[np.ndarray]:
    """Hull vertex arrays from CoACD, run in a child process (``bigrasp.sim.coacd_process``: a crash
    of the C++ library must not take the caller with it). Its OpenMP threads follow
    ``OMP_NUM_THREADS``."""
    import subprocess
    import sys
    params = {"threshold": cfg.coacd_threshold, "max_convex_hull": cfg.coacd_max_hulls,
              "preprocess_mode": cfg.coacd_preprocess, "preprocess_resolution": cfg.coacd_preprocess_resolution,
              "mcts_iterations": cfg.coacd_mcts_iterations, "mcts_max_depth": cfg.coacd_mcts_depth,
              "seed": cfg.coacd_seed}
    out = folder / f".coacd.{os.getpid()}.{threading.get_ident()}.npz"
    try:
        command = COACD_WORKER or [sys.executable, "-m", "bigrasp.sim.coacd_process"]
        done = subprocess.run([*command, str(mesh_path), str(out), json.dumps(params)], capture_output=True, text=True)
        if -done.returncode in STOP_SIGNALS:
            raise DecompositionStopped(f"CoACD on {mesh_path} was stopped by signal {-done.returncode}: nothing cached")
        if done.returncode != 0:
            tail = (done.stderr or "").strip().splitlines()[-1:] or [f"exit status {done.returncode}"]
            raise RuntimeError(f"CoACD exited with status {done.returncode}: {tail[0]}")
        with np.load(out) as z:
            return [z[k] for k in sorted(z.files)]
    finally:
        out.unlink(missing_ok=True)


def _decompose(mesh_path: Path, folder: Path, cfg: ObjectBodyConfig) -> tuple[list[trimesh.Trimesh], str]:
    method = cfg.decomposition
    name = {"vhacd": "VHACD", "coacd": "CoACD"}[method]
    try:
        parts = _run_coacd(mesh_path, folder, cfg) if method == "coacd" else _run_vhacd(mesh_path, folder, cfg)
    except DecompositionStopped:
        raise                 # not the mesh's failure: a VHACD fallback cached now would stay its shape
    except Exception as exc:  # pybullet raises bare errors on unreadable meshes; CoACD on degenerate ones
        parts = []
        if method == "coacd":   # VHACD at its fine setting keeps more of a thin part than one hull
            log.warning("CoACD failed on %s (%s); using VHACD", mesh_path, exc)
            fine = replace(cfg, decomposition="vhacd", vhacd_resolution=400_000, vhacd_concavity=0.001)
            try:
                parts, method, name = _run_vhacd(mesh_path, folder, fine), "vhacd", "VHACD"
            except Exception as exc2:  # noqa: BLE001
                log.warning("VHACD failed on %s too (%s); using the convex hull", mesh_path, exc2)
        else:
            log.warning("%s failed on %s (%s); using the convex hull", name, mesh_path, exc)
    hulls = []
    for v in parts:
        try:
            hulls.append(trimesh.Trimesh(v).convex_hull)
        except Exception as exc:  # a flat or degenerate part (qhull refuses it): skip it
            log.info("skipping a degenerate %s part of %s (%s)", name, mesh_path, exc)
    hulls = [h for h in hulls if h.volume > 1e-12]
    if hulls:
        return hulls, method
    log.warning("%s gave no hulls for %s; falling back to its convex hull", name, mesh_path)
    mesh = trimesh.load(mesh_path, force="mesh", process=True)
    if mesh.is_empty or len(mesh.vertices) < 4:
        raise InputError(mesh_path, "mesh has no usable geometry")
    return [mesh.convex_hull], "convex_hull"


def _solid_mass_properties(mesh_path: Path, hulls: trimesh.Trimesh) -> tuple[dict, str]:
    """Unit-density mass properties of the watertight input mesh (exact), else of the hulls (the
    decomposition's voxelisation slightly inflates thin parts)."""
    try:
        mesh = trimesh.load(mesh_path, force="mesh", process=True)
        if mesh.is_watertight and mesh.volume > 1e-12:
            return mesh.mass_properties, "mesh"
    except Exception as exc:  # unreadable by trimesh but readable by VHACD: use the hulls
        log.info("trimesh could not read %s (%s)", mesh_path, exc)
    return hulls.mass_properties, "hulls"


def _atomic_write(path: Path, text: str) -> None:
    """Readers in other processes (parallel workers share the cache) never see half a file, and two
    threads writing the same file (the grasp stage's trials side by side) never share a temporary."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")   # processes and threads
    tmp.write_text(text)
    os.replace(tmp, path)


def _build_cache(mesh_path: Path, folder: Path, cfg: ObjectBodyConfig) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    hulls, method = _decompose(mesh_path, folder, cfg)
    names = []
    for i, h in enumerate(hulls):
        names.append(f"hull_{i:03d}.obj")
        h.export(folder / names[-1])
    solid = trimesh.util.concatenate(hulls)
    props, source = _solid_mass_properties(mesh_path, solid)
    meta = {"method": method, "hulls": names, "volume": float(props["volume"]), "mass_source": source,
            "center_of_mass": props["center_mass"].tolist(),
            "unit_density_inertia": props["inertia"].tolist(),
            "z_min": float(solid.vertices[:, 2].min()), "source": str(mesh_path),
            "params": cfg.decomposition_key()}
    _atomic_write(folder / "meta.json", json.dumps(meta, indent=1))  # last: marks the entry complete
    return meta


def _principal_axes(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments (3,) and the URDF rpy (3,) of the principal frame (PyBullet keeps only
    the diagonal of a URDF inertia tensor, so the frame must be rotated instead)."""
    from scipy.spatial.transform import Rotation
    moments, axes = np.linalg.eigh(inertia)   # columns are principal axes
    if np.linalg.det(axes) < 0:
        axes[:, 0] *= -1.0
    return moments, Rotation.from_matrix(axes).as_euler("xyz")


def _urdf_text(name: str, hulls: list[str], visual: Path, mass: float, com: np.ndarray,
               inertia: np.ndarray) -> str:
    xyz = " ".join(f"{c:.9g}" for c in com)
    moments, rpy = _principal_axes(inertia)
    rpy_s = " ".join(f"{a:.9g}" for a in rpy)
    cols = "\n".join(f'    <collision><geometry><mesh filename="{h}"/></geometry></collision>' for h in hulls)
    return f"""<?xml version="1.0"?>
<robot name="{name}">
  <link name="object">
    <inertial><origin xyz="{xyz}" rpy="{rpy_s}"/><mass value="{mass:.9g}"/>
      <inertia ixx="{moments[0]:.9g}" ixy="0" ixz="0" iyy="{moments[1]:.9g}" iyz="0" izz="{moments[2]:.9g}"/>
    </inertial>
    <visual><geometry><mesh filename="{visual}"/></geometry></visual>
{cols}
  </link>
</robot>
"""


def prepare_object(mesh_path: str | Path, cfg: ObjectBodyConfig | None = None,
                   mass: float | None = None) -> ObjectAsset:
    """Decompose (or reuse the cached decomposition of) ``mesh_path`` and write its URDF."""
    cfg = cfg or ObjectBodyConfig()
    cfg.validate()
    mesh_path = Path(mesh_path)
    if not mesh_path.is_file():
        raise InputError(mesh_path, "mesh file not found")
    if mass is not None and not mass > 0:
        raise InputError(mesh_path, f"mass must be positive, got {mass}")
    folder = _cache_folder(mesh_path, cfg)
    meta_path = folder / "meta.json"
    with locked(folder.with_name(folder.name + ".lock")):  # two workers on one mesh: one decomposes
        cache_hit = meta_path.is_file()
        meta = json.loads(meta_path.read_text()) if cache_hit else _build_cache(mesh_path, folder, cfg)
    volume = meta["volume"]
    m = float(mass) if mass is not None else cfg.density * volume
    inertia = np.asarray(meta["unit_density_inertia"]) * (m / volume)  # (3, 3)
    com = np.asarray(meta["center_of_mass"])
    # The entry is keyed by the mesh's CONTENT, so the same mesh may come back from another path
    # (a later run, another temp dir): the URDF must not point at the first caller's file. The
    # visual mesh is therefore copied into the entry and referenced relatively.
    visual = folder / f"visual{mesh_path.suffix.lower()}"
    if not visual.is_file():
        tmp = folder / f".visual.{os.getpid()}.{threading.get_ident()}.tmp"
        shutil.copyfile(mesh_path, tmp)
        os.replace(tmp, visual)
    urdf = folder / f"object_{m:.6g}kg_v3.urdf"
    if not urdf.is_file():
        _atomic_write(urdf, _urdf_text(mesh_path.stem, meta["hulls"], Path(visual.name), m, com, inertia))
    return ObjectAsset(urdf, [folder / h for h in meta["hulls"]], m, volume, com, inertia,
                       float(meta["z_min"]), meta["method"], cache_hit)


def load_object(client: int, asset: ObjectAsset, cfg: ObjectBodyConfig, base_position) -> int:
    """Load the object URDF (mesh frame placed at ``base_position``) and set its friction."""
    import pybullet as p
    body = p.loadURDF(str(asset.urdf_path), basePosition=list(map(float, base_position)),
                      flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=cfg.lateral_friction,
                     spinningFriction=cfg.spinning_friction, rollingFriction=cfg.rolling_friction,
                     physicsClientId=client)
    return body
