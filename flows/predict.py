"""`bigrasp predict`: the trained method on a user's meshes.

The command calls ``run_predict`` directly (no Prefect server start-up for a quick prediction);
``predict_flow`` wraps the same call as a Prefect flow for scheduled or batch use."""
from __future__ import annotations

import tempfile
from pathlib import Path

from prefect import flow

from bigrasp import tracking
from bigrasp.predict import PredictOptions, load_models, predict_many


def run_predict(cfg: dict, meshes: list[str], out: str, *, model: str | None = None,
                grasp: bool = False, simulate: bool = False, on_written=None, mass: float | None = None) -> dict:
    """``mass`` (kg, `--mass`) is every mesh's mass in the lift test (else each one's sidecar or table)."""
    t = cfg["tracking"]
    tracking.configure(t.get("uri"), t.get("root"))
    with tempfile.TemporaryDirectory(prefix="bigrasp-model-") as tmp:   # loaded into memory, then gone
        models = load_models(model, lambda ref: tracking.download_model_set(ref, Path(tmp)))
    data = cfg["data"]
    opts = PredictOptions(n_points=int(data["n_points"]), units=data["units"], up=data["up"],
                          seed=int(cfg["seed"]), max_faces=int(data["max_faces"]))
    after = None
    if grasp or simulate:
        from bigrasp.grasp.predict_grasp import predict_grasp_hook

        after = predict_grasp_hook(cfg, simulate, mass=mass)
    # several meshes' grasps side by side in grasp.workers processes (bigrasp.predict.predict_many)
    written, errors = predict_many(meshes, models, out, opts, after=after, device=cfg.get("device", "cpu"),
                                   on_written=on_written, workers=int(cfg.get("grasp", {}).get("workers", 1)))
    return {"written": written, "errors": errors}


@flow(name="bigrasp-predict")
def predict_flow(cfg: dict, meshes: list[str], out: str, model: str | None = None,
                 grasp: bool = False, simulate: bool = False, mass: float | None = None) -> dict:
    return run_predict(cfg, meshes, out, model=model, grasp=grasp, simulate=simulate, mass=mass)
