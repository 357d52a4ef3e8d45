"""One object through the trained method (paper Fig. 2):
S° = SSPN(patches) → S = S° + CM(P, S°) → B by iterated BSPN → L̂ = BCPN(P, B)·[B ≥ τ]
→ B_r = B + R (physics-aware refinement) → K-means contacts. All in the normalised frame."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from .contacts import Contacts, extract_contacts
from .errors import InputError
from .model_set import ModelSet
from .nets.bcpn import predict_labels
from .nets.correction import apply_correction
from .nets.sspn import sspn_saliency_map
from .physics import balance_distance
from .refinement import RefineResult, refine_saliency
from .training.iterative import predict_bimanual


@dataclass
class Prediction:
    s0: np.ndarray            # (N,) SSPN single-hand saliency
    s: np.ndarray             # (N,) corrected single-hand saliency
    b: np.ndarray             # (N,) bimanual saliency (BSPN, iterated)
    labels: np.ndarray        # (N,) predicted contact labels (BCPN, masked by τ)
    b_refined: np.ndarray     # (N,) after physics-aware refinement (== b when it is off)
    contacts: Contacts
    refine: RefineResult | None
    bspn_history: list[dict] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    fallbacks: list[str] = field(default_factory=list)   # where a stage could not run as the paper says

    @property
    def balance_distance(self) -> float:
        """Of the two hands' contact centres, in the normalised frame."""
        return float(balance_distance(self.contacts.left_center, self.contacts.right_center))


def predict_object(models: ModelSet, points: np.ndarray, normals: np.ndarray, *,
                   use_refinement: bool | None = None) -> Prediction:
    """``points`` (N, 3) normalised (centre of mass at 0, radius 1, z up), ``normals`` (N, 3)."""
    cfg, t = models.config, {}
    p = np.asarray(points, np.float32)
    with torch.inference_mode():
        t0 = time.perf_counter()
        s0 = sspn_saliency_map(models.sspn, p, normals)
        t["sspn"] = time.perf_counter() - t0
        s = apply_correction(models.correction, p, s0) if cfg.use_correction else s0
        t["correction"] = time.perf_counter() - t0 - t["sspn"]
        t1 = time.perf_counter()
        b, hist = predict_bimanual(models.bspn, p, s, cfg.bspn, chain=models.bspn_chain)
        b = np.clip(np.asarray(b, np.float32), 0.0, 1.0)
        labels = predict_labels(models.bcpn, p, b, cfg.bcpn_tau, s=s)
        t["bspn_bcpn"] = time.perf_counter() - t1
    refine_on = cfg.use_refinement if use_refinement is None else use_refinement
    fallbacks: list[str] = []
    t2 = time.perf_counter()
    ref = _refine(p, b, labels, cfg) if refine_on else None
    if refine_on and ref is None:  # τ masked away a side: choose the pair on BCPN's own labels
        with torch.inference_mode():
            unmasked = predict_labels(models.bcpn, p, b, 0.0, s=s)
        ref = _refine(p, b, unmasked, cfg)
        if ref is not None:
            fallbacks.append("refinement pair from BCPN's labels without the B >= tau mask: the mask "
                             "left no right-hand (or only right-hand) point")
        else:   # BCPN itself has one side only: the sides of the contacts' fallback
            ref = _refine(p, b, _salient_pair_labels(p, b), cfg)
            fallbacks.append("refinement pair from the two most salient regions: BCPN labelled no "
                             "right-hand (or only right-hand) point")
    b_r = ref.b_refined if ref is not None else b
    t["refine"] = time.perf_counter() - t2
    t3 = time.perf_counter()
    try:
        contacts = extract_contacts(p, b_r, labels, cfg.contacts)
    except InputError:
        contacts = salient_pair_contacts(p, b_r)
        fallbacks.append("contacts from the two most salient regions: the labels left a hand empty")
    t["contacts"] = time.perf_counter() - t3
    return Prediction(s0, s, b, labels, np.asarray(b_r, np.float32), contacts, ref, hist, t, fallbacks)


def salient_pair_contacts(points: np.ndarray, b: np.ndarray, share: float = 0.1) -> Contacts:
    """Fallback when the predicted labels leave a hand without points: the top ``share`` of points
    by saliency split in two by 2-means on position; the more salient half is the right hand."""
    from sklearn.cluster import KMeans
    from threadpoolctl import threadpool_limits

    top = np.argsort(-b, kind="stable")[: max(4, int(share * len(b)))]
    with threadpool_limits(1):
        km = KMeans(n_clusters=2, n_init=4, random_state=0).fit(points[top])
    halves = [top[km.labels_ == k] for k in (0, 1)]
    right, left = sorted(halves, key=lambda h: -float(b[h].mean()))
    rest = np.setdiff1d(np.arange(len(b)), top)
    return Contacts(left_idx=np.sort(left), right_idx=np.sort(right), rest_idx=rest,
                    left_center=points[left].mean(0), right_center=points[right].mean(0))


def _salient_pair_labels(points: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Labels 1 (right) / 2 (left) on the two halves ``salient_pair_contacts`` finds, 0 elsewhere:
    the sides refinement pairs when BCPN found only one. Measured on the default quick model's 80
    test objects: 2 objects (a mug, a kitchen pot) had no refinement and no balance distance
    before; with these sides both reach w_r."""
    pair = salient_pair_contacts(points, b)
    labels = np.zeros(len(b), np.int64)
    labels[pair.right_idx], labels[pair.left_idx] = 1, 2
    return labels


def _refine(points, b, labels, cfg) -> RefineResult | None:
    """Refinement needs a right-labelled point and a not-right one; without them it cannot run
    (refine=None). ``predict_object`` then retries with BCPN's labels before the B >= τ mask (on
    an object where every B is below τ the mask leaves no right point although BCPN found one),
    and says so in the prediction's fallbacks."""
    try:
        return refine_saliency(points, b, labels, cfg.refine)
    except InputError:
        return None
