"""Wiring of the learning stages: SSPN → CM → BSPN → BCPN → the model set."""
from __future__ import annotations

from bigrasp.tasks import learning as L


def train_models(cfg: dict, built: dict, cache_dir: str) -> dict:
    """Returns {"model_dir", "histories": {stage: path}} for the dataset in ``built``."""
    root, stamp, tr, dev = built["root"], built["stamp"], cfg["train"], cfg.get("device", "cpu")
    train_ids = [s["id"] for s in built["specs"] if s["split"] == "train"]
    all_ids = [s["id"] for s in built["specs"]]
    sspn = L.train_sspn_task(cache_dir, root=root, stamp=stamp, train_ids=train_ids, cfg=tr["sspn"], device=dev)
    s0 = L.sspn_maps_task(cache_dir, root=root, stamp=stamp, ids=all_ids, model=sspn["model"], device=dev)
    cm = L.train_correction_task(cache_dir, root=root, stamp=stamp, train_ids=train_ids,
                                 cfg=tr["correction"], s0_maps=s0["maps"], device=dev)
    s = L.correction_maps_task(cache_dir, root=root, stamp=stamp, ids=all_ids, model=cm["model"],
                               s0_maps=s0["maps"], device=dev)
    bspn = L.train_bspn_task(cache_dir, root=root, stamp=stamp, train_ids=train_ids, cfg=tr["bspn"],
                             s_maps=s["maps"], device=dev)
    b = L.bspn_maps_task(cache_dir, root=root, stamp=stamp, ids=train_ids, model=bspn["model"],
                         cfg=tr["bspn"], s_maps=s["maps"], device=dev)
    bcpn = L.train_bcpn_task(cache_dir, root=root, stamp=stamp, train_ids=train_ids, cfg=tr["bcpn"],
                             bspn_cfg=tr["bspn"], b_maps=b["maps"], s_maps=s["maps"], device=dev)
    ms = L.model_set_task(cache_dir, sspn=sspn["model"], correction=cm["model"], bspn=bspn["model"],
                          bcpn=bcpn["model"], train=tr, inference=cfg["inference"])
    histories = {"sspn": sspn["history"], "correction": cm["history"], "bspn": bspn["history"],
                 "bcpn": bcpn["history"]}
    return {"model_dir": ms["model_dir"], "histories": histories}
