"""The grasp step of `bigrasp predict --grasp/--simulate`: both hands on the predicted contacts of a
user's mesh (``predict_grasp_hook``, run by ``bigrasp.predict.predict_many`` after each mesh's
contacts), with the object's mass taken from ``--mass``, a ``<stem>.mass.txt`` sidecar or the tables."""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

from bigrasp.grasp.masses import mass_plausibility, object_mass, sidecar_mass, sidecar_path
from bigrasp.grasp.study import GraspStudyConfig, grasp_trial, strict_json, study_config

log = logging.getLogger(__name__)


def simulator_mesh_path(out: Path, source: str | Path) -> Path:
    """Where `bigrasp predict --simulate` writes the repaired mesh (metres, z up) that the simulator
    loads: named as the input file, because the object's real mass is looked up by file stem (the
    YCB mass table, ``grasp.study.ycb_sources``). Under another name a scanned YCB object would be
    simulated at the uniform density's mass (the plate at 0.029 kg instead of 0.279, the wrench at
    0.010 instead of 0.252)."""
    return Path(out) / f"{Path(source).stem}.obj"


def predict_method(grasp: dict, simulate: bool) -> str:
    """The trial method of `bigrasp predict --grasp/--simulate`: "ours", or "ours_checked" (the grasp
    chosen by the simulated check, ``grasp.check``) when it simulates."""
    return "ours_checked" if simulate and grasp.get("check") else "ours"


def given_mass(path: Path, mass: float | None, simulate: bool) -> tuple[float | None, str]:
    """The mass a user gave for ``path``: (``--mass``, "user"), else (its ``<stem>.mass.txt`` sidecar,
    "sidecar"), else (None, "user"). The sidecar is read only for a lift test that ``--mass`` leaves
    to it; a malformed one is an ``InputError`` naming the file (it costs only this mesh)."""
    if mass is not None:
        return float(mass), "user"
    if simulate:
        side = sidecar_mass(path)
        if side is not None:
            return side, "sidecar"
    return None, "user"


def density_mass_warning(path: Path, mesh_m: Path, extents, study: GraspStudyConfig) -> str | None:
    """``mass_plausibility`` of the simulator's density x volume mass, when no table has this mesh."""
    from bigrasp.sim.object_body import prepare_object

    if object_mass(mesh_m, "unknown", study.masses, study.ycb_sources)[1] != "density":
        return None
    estimate = prepare_object(mesh_m, study.lift.object).mass   # the decomposition is cached for the trial
    return mass_plausibility(estimate, extents, sidecar=sidecar_path(path).name)


def predict_grasp_hook(cfg: dict, simulate: bool, mass: float | None = None) -> "PredictGrasp":
    """For `bigrasp predict --grasp/--simulate`: both hands on the predicted contacts of a user's mesh.
    ``mass`` (kg, `--mass`) is every mesh's lift-test mass; else a mesh's ``<stem>.mass.txt`` sidecar's."""
    return PredictGrasp(study_config(cfg.get("grasp", {})), predict_method(cfg.get("grasp", {}), simulate),
                        simulate, mass)


@dataclass
class PredictGrasp:
    """The grasp step of one mesh, in two parts so that ``predict_many`` can run the second in a
    worker process: ``prepare`` (the simulator's mesh written, the mass looked up and judged, in
    the command's process) and ``run`` (the synthesis, the lift and the summary file). Called
    whole, it is both, here."""

    study: GraspStudyConfig
    method: str
    simulate: bool
    mass: float | None = None

    def __call__(self, path: Path, out: Path, ctx: dict) -> list[str]:
        return self.run(self.prepare(path, out, ctx))

    def prepare(self, path: Path, out: Path, ctx: dict) -> dict:
        loaded, sample, frame, pred = ctx["loaded"], ctx["sample"], ctx["frame"], ctx["prediction"]
        kg, kg_source = given_mass(path, self.mass, self.simulate)
        mesh_m = simulator_mesh_path(out, path)   # the repaired mesh in metres, z up: what the simulator loads
        loaded.mesh.export(mesh_m)
        rec = SimpleNamespace(id=path.stem, category="unknown", points=sample.points, normals=sample.normals,
                              labels=None, saliency=pred.s, center=frame.center, scale=frame.scale,
                              mesh_path=str(mesh_m), mass=kg, mass_source=kg_source)
        warning = (density_mass_warning(path, mesh_m, loaded.mesh.extents, self.study)
                   if self.simulate and kg is None else None)
        if warning:
            log.warning("%s: %s", path, warning)
        c = pred.contacts
        return {"rec": rec, "left": sample.points[c.left_idx], "right": sample.points[c.right_idx], "out": Path(out),
                "warning": warning}

    def run(self, job: dict) -> list[str]:
        out = job["out"]
        row = grasp_trial(job["rec"], self.method, job["left"], job["right"], self.study, work_dir=out, picture=True,
                          simulate=self.simulate)
        if job["warning"]:
            row["mass_warning"] = job["warning"]
        files = [str(out / "grasp.json")] + ([str(out / "sim.json")] if self.simulate else [])
        (out / "grasp_summary.json").write_text(json.dumps(strict_json(row), indent=2, default=str, allow_nan=False))
        return files
