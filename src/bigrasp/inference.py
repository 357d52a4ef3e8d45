"""One object through the trained method (paper Fig. 2):
S° = SSPN(patches) → S = S° + CM(P, S°) → B by iterated BSPN → L̂ = BCPN(P, B)·[B ≥ τ]
→ B_r = B + R (physics-aware refinement) → K-means contacts. All in the normalised frame."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from .contacts import CONTACT_METHODS, Contacts, extract_contacts, mask_labels
from .errors import InputError
from .hand_contacts import HandContacts, hand_contacts
from .model_set import ModelSet
from .nets.bcpn import label_probabilities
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
    hands: HandContacts | None = None                     # the hands' sets (contacts.method=patch)
    w_r: float = 0.12                                     # the balance threshold the refinement used
    pair_balance: float = float("nan")                    # Eq. 7 of the (refined) pair's two points

    @property
    def balance_distance(self) -> float:
        """Eq. 7 of the two hands' output contact centres, in the normalised frame."""
        return float(balance_distance(self.contacts.left_center, self.contacts.right_center))

    @property
    def balanced(self) -> bool:
        """The output contacts are balanced: their centres' Eq. 7 distance is below w_r."""
        return self.balance_distance < self.w_r


def predict_object(models: ModelSet, points: np.ndarray, normals: np.ndarray, *,
                   use_refinement: bool | None = None, scale: float | None = None) -> Prediction:
    """``points`` (N, 3) normalised (centre of mass at 0, radius 1, z up), ``normals`` (N, 3);
    ``scale``: metres per normalised unit (the object's size), needed by the default hand-sized
    contacts (``inference.contacts.method=patch``)."""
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
        probs = label_probabilities(models.bcpn, p, b, s=s)            # (N, 3), one BCPN pass
        labels = mask_labels(probs.argmax(axis=1), b, cfg.bcpn_tau)   # BCPN's labels, masked by B >= τ
        t["bspn_bcpn"] = time.perf_counter() - t1
    refine_on = cfg.use_refinement if use_refinement is None else use_refinement
    patch = cfg.contacts.method == "patch"
    if cfg.contacts.method not in CONTACT_METHODS:
        raise InputError("inference.contacts.method", f"{cfg.contacts.method!r} is not one of {CONTACT_METHODS}")
    if patch and scale is None:
        raise InputError("scale", "hand-sized contacts (inference.contacts.method=patch) need the object's "
                                  "size: pass scale= (metres per normalised unit)")
    fallbacks: list[str] = []
    t2 = time.perf_counter()
    hands, ref = None, None
    if patch or refine_on:
        sides, note = _pair_sides(p, b, labels, probs.argmax(axis=1))
        if note:
            fallbacks.append(note)
    if patch:
        p_right = probs[:, 1]
        hands = hand_contacts(p, b, sides, scale, cfg.refine, cfg.contacts, refine=refine_on,
                              right_hand=(sides == 1) | (labels == 1),
                              tie_break=np.where(sides == 1, p_right, 1.0 - p_right))
        ref, contacts = hands.refine, hands.contacts
        fallbacks.extend(hands.notes)
    elif refine_on:
        ref = refine_saliency(p, b, sides, cfg.refine)
    b_r = ref.b_refined if ref is not None else b
    t["refine"] = time.perf_counter() - t2
    t3 = time.perf_counter()
    if not patch:
        try:
            contacts = extract_contacts(p, b_r, labels, cfg.contacts)
        except InputError:
            contacts = salient_pair_contacts(p, b_r)
            fallbacks.append("contacts from the two most salient regions: the labels left a hand empty")
    t["contacts"] = time.perf_counter() - t3
    pair = hands.anchors if hands is not None else (ref.pair_after if ref is not None else None)
    pair_d = float(balance_distance(p[pair[1]], p[pair[0]])) if pair is not None else float("nan")
    return Prediction(s0, s, b, labels, np.asarray(b_r, np.float32), contacts, ref, hist, t, fallbacks,
                      hands=hands, w_r=cfg.refine.w_r, pair_balance=pair_d)


def _pair_sides(p: np.ndarray, b: np.ndarray, labels: np.ndarray, unmasked: np.ndarray
                ) -> tuple[np.ndarray, str | None]:
    """The sides the refinement pair (and the hands' sets) are chosen on: the predicted labels when
    they hold a right-hand point and a not-right one; else BCPN's labels before the B >= τ mask (on
    an object where every B is below τ the mask leaves no right point although BCPN found one); else
    the two most salient regions. The note says which fallback was taken."""
    if _two_sided(labels):
        return labels, None
    if _two_sided(unmasked):
        return unmasked, ("refinement pair from BCPN's labels without the B >= tau mask: the mask "
                          "left no right-hand (or only right-hand) point")
    return _salient_pair_labels(p, b), ("refinement pair from the two most salient regions: BCPN labelled no "
                                        "right-hand (or only right-hand) point")


def _two_sided(labels: np.ndarray) -> bool:
    right = np.asarray(labels) == 1
    return bool(right.any() and not right.all())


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
