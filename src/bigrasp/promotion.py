"""Scheduled re-training: has the data changed, and should a new model set replace the champion?

Two pieces, both free of Prefect and MLflow (the retrain flow wires them to the registry):

* ``data_fingerprint`` — a hash of the files a model is trained from, so new objects or corrected
  annotations (a changed label file, a rebuilt record) give a new fingerprint and unrelated files
  (pictures, notes) do not;
* ``decide`` — the promotion rule: the candidate becomes the champion unless it is worse on the
  chosen test metric than the current champion (beyond a tolerance).
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

from .datasets.config import MESH_SUFFIXES
from .errors import InputError

DATA_SUFFIXES = (".npz", ".npy", ".parquet")   # records, manifest, stage arrays, per-face parts
_CHUNK = 1 << 20


def is_data_file(path: Path) -> bool:
    """Meshes, label files (``*.labels.*``), records/arrays and manifests; never hidden files."""
    name = path.name.lower()
    if any(part.startswith(".") for part in path.parts):
        return False
    return ".labels." in name or path.suffix.lower() in MESH_SUFFIXES + DATA_SUFFIXES


def _content_hash(path: Path) -> str:
    """SHA-256 of a file's content, read in chunks (numpy writes ``.npz`` members with a fixed zip
    timestamp, so rewriting identical arrays keeps the hash)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(_CHUNK), b""):
            h.update(chunk)
    return h.hexdigest()


def data_files(folder: str | Path) -> list[tuple[str, int, str]]:
    """``(relative path, size in bytes, content hash)`` of every data file under ``folder``,
    sorted by path (POSIX separators) so the listing is the same on every machine."""
    root = Path(folder).expanduser()
    if not root.is_dir():
        raise InputError(root, "not a folder" if root.exists() else "no such folder")
    rows = []
    for p in root.rglob("*"):
        rel = p.relative_to(root)
        if p.is_file() and is_data_file(rel):
            rows.append((rel.as_posix(), p.stat().st_size, _content_hash(p)))
    return sorted(rows)


def data_fingerprint(folder: str | Path) -> str:
    """A 16-hex-digit fingerprint of a dataset folder or a user's mesh folder: the hash of the sorted
    ``(path, size, content hash)`` rows of its data files (see ``is_data_file``)."""
    h = hashlib.sha256()
    for rel, size, digest in data_files(folder):
        h.update(f"{rel}\t{size}\t{digest}\n".encode())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class PromotionRule:
    """Which test metric decides a promotion. ``tolerance`` is how much worse than the champion a
    candidate may be and still be promoted; ``secondary`` breaks ties on the metric."""

    metric: str = "test/bcacr"
    higher_is_better: bool = True
    tolerance: float = 0.0
    secondary: str | None = "test/balance_ok_rate"
    secondary_higher_is_better: bool = True


@dataclass(frozen=True)
class Decision:
    promote: bool
    reason: str


def _finite(metrics: dict, key: str | None) -> float | None:
    if key is None or metrics.get(key) is None:
        return None
    try:
        v = float(metrics[key])
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _sign(higher_is_better: bool) -> float:
    return 1.0 if higher_is_better else -1.0


def decide(candidate: dict, champion: dict | None, rule: PromotionRule = PromotionRule()) -> Decision:
    """Promote the candidate or keep the champion.

    * no champion → promote;
    * the candidate's metric missing or NaN/inf → keep (an unmeasured model never replaces one);
    * the champion's metric missing or NaN → promote (a measured model replaces an unmeasured one);
    * candidate worse than ``champion - tolerance`` (``+`` when lower is better) → keep;
    * a tie on the metric (``|difference| <= tolerance``; exact equality when the tolerance is 0)
      is broken by ``secondary``: keep only when both have it finite and the candidate's is worse;
    * otherwise (better, tied, or within tolerance) → promote: ties go to the candidate, which was
      trained on the newer data.
    """
    m = rule.metric
    if champion is None:
        return Decision(True, "no champion yet")
    cand, champ = _finite(candidate, m), _finite(champion, m)
    if cand is None:
        return Decision(False, f"candidate has no finite {m}")
    if champ is None:
        return Decision(True, f"champion has no finite {m}; candidate {m}={cand:.4f}")
    gain = _sign(rule.higher_is_better) * (cand - champ)     # > 0: candidate better
    versus = f"{m} {cand:.4f} vs champion {champ:.4f}"
    if gain < -rule.tolerance:
        what = "candidate worse" if gain < 0 else "candidate not better by the required margin"
        return Decision(False, f"{what}: {versus} (tolerance {rule.tolerance:g})")
    if abs(gain) <= rule.tolerance:
        s_cand, s_champ = _finite(candidate, rule.secondary), _finite(champion, rule.secondary)
        if s_cand is not None and s_champ is not None and \
                _sign(rule.secondary_higher_is_better) * (s_cand - s_champ) < 0:
            return Decision(False, f"tied on {versus}; worse on {rule.secondary} "
                                   f"{s_cand:.4f} vs {s_champ:.4f}")
        return Decision(True, f"tied on {versus}: the newer data wins")
    return Decision(True, f"candidate better: {versus}")


@dataclass
class RetrainConfig:
    """The ``retrain`` group of ``conf/``: when to retrain and how a candidate is judged."""

    force: bool = False                     # retrain even when the data fingerprint is unchanged
    metric: str = "test/bcacr"              # the deciding test metric (paper Sec. 4.2: BCACR)
    higher_is_better: bool = True
    tolerance: float = 0.0                  # < 0 demands a margin of improvement
    secondary: str | None = "test/balance_ok_rate"
    experiment: str = "bigrasp-retrain"     # the MLflow experiment of retrain runs
    reevaluate_champion: bool = True        # score the champion on the same test split

    def validate(self) -> None:
        import math
        if not math.isfinite(self.tolerance):     # NaN would make every comparison promote
            raise ValueError(f"retrain.tolerance must be a finite number, got {self.tolerance}")
        for name in ("metric", "secondary"):
            value = getattr(self, name)
            if value is not None and not str(value).startswith("test/"):
                raise ValueError(f"retrain.{name} must name a test metric (test/...), got {value!r}")

    def rule(self) -> PromotionRule:
        return PromotionRule(metric=self.metric, higher_is_better=self.higher_is_better,
                             tolerance=self.tolerance, secondary=self.secondary)
