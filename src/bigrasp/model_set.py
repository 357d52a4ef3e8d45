"""The trained model set — SSPN, CM, BSPN, BCPN — with the configs inference needs, saved as a
folder of ``torch.save`` state files (loaded with ``weights_only=True``) plus ``model_set.json``."""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import torch

from .configs import from_mapping
from .contacts import ContactConfig
from .errors import InputError, ModelNotFoundError
from .nets.bcpn import BCPN
from .nets.bspn import BSPN
from .nets.correction import CorrectionModule
from .nets.sspn import SSPN
from .refinement import RefineConfig
from .training.bspn_trainer import BSPNTrainConfig, build_bspn, chain_from_states
from .training.correction_trainer import correction_from_state, correction_to_state
from .training.sspn_trainer import sspn_from_state, sspn_to_state

FILES = ("sspn.pt", "correction.pt", "bspn.pt", "bcpn.pt", "model_set.json")


@dataclass
class InferenceConfig:
    """What inference needs besides the weights; saved with the model set, overridable."""

    bspn: BSPNTrainConfig = field(default_factory=BSPNTrainConfig)   # variant switches, m, σ_s, σ_p
    bcpn_tau: float = 0.5                                            # l_i · [b_i >= τ]
    bcpn_arch: dict = field(default_factory=dict)                    # enc/dec widths, norm
    refine: RefineConfig = field(default_factory=RefineConfig)
    contacts: ContactConfig = field(default_factory=ContactConfig)
    use_refinement: bool = True                                      # False: ablation baseline 7
    use_correction: bool = True


@dataclass
class ModelSet:
    sspn: SSPN
    correction: CorrectionModule
    bspn: BSPN
    bcpn: BCPN
    config: InferenceConfig
    bspn_chain: list = field(default_factory=list)   # update-time BSPN snapshots (replay_chain)

    def to(self, device) -> "ModelSet":
        """Move every network (the snapshots too) to ``device`` in place; returns ``self``."""
        for m in (self.sspn, self.correction, self.bspn, self.bcpn, *self.bspn_chain):
            m.to(device)
        return self

    def save(self, folder: str | Path) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        _atomic_save(sspn_to_state(self.sspn), folder / "sspn.pt")
        _atomic_save(correction_to_state(self.correction), folder / "correction.pt")
        _atomic_save({"model": self.bspn.state_dict(),
                      "snapshots": [m.state_dict() for m in self.bspn_chain]}, folder / "bspn.pt")
        _atomic_save({"model": self.bcpn.state_dict()}, folder / "bcpn.pt")
        (folder / "model_set.json").write_text(json.dumps(dataclasses.asdict(self.config), indent=2))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> "ModelSet":
        folder = Path(folder)
        missing = [f for f in FILES if not (folder / f).is_file()]
        if missing:
            raise ModelNotFoundError(folder, f"not a bigrasp model set (missing {', '.join(missing)})")
        try:
            raw = json.loads((folder / "model_set.json").read_text())
            if isinstance(raw.get("bspn"), dict):   # sets saved before the yaw frame existed
                raw["bspn"].setdefault("canonical_yaw", False)
                raw["bspn"].pop("inference_updates", None)   # a field early model sets saved, no longer used
            cfg = from_mapping(InferenceConfig, raw, "model_set")
            sspn = sspn_from_state(load_weights(folder / "sspn.pt"))
            correction = correction_from_state(load_weights(folder / "correction.pt"))
            bspn = build_bspn(cfg.bspn)
            bspn_state = load_weights(folder / "bspn.pt")
            bspn.load_state_dict(bspn_state["model"])
            chain = chain_from_states(cfg.bspn, bspn_state.get("snapshots"))
            bcpn = BCPN(**{k: tuple(v) if isinstance(v, list) else v for k, v in cfg.bcpn_arch.items()})
            bcpn.load_state_dict(load_weights(folder / "bcpn.pt")["model"])
        except (RuntimeError, KeyError, ValueError, json.JSONDecodeError) as exc:
            raise InputError(folder, f"model set does not load ({type(exc).__name__}: {exc})") from exc
        for m in (sspn, correction, bspn, bcpn):
            m.eval()
        return cls(sspn, correction, bspn, bcpn, cfg, bspn_chain=chain)


def _atomic_save(obj, path: Path) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save(cpu_state(obj), tmp)
    tmp.replace(path)


def cpu_state(obj):
    """``obj`` (nested dicts/lists of tensors) with every tensor on the CPU: a set trained on a GPU
    saves the same bytes' worth of state as one trained on the CPU and loads anywhere."""
    if isinstance(obj, torch.Tensor):
        return obj.detach().cpu()
    if isinstance(obj, dict):
        return type(obj)((k, cpu_state(v)) for k, v in obj.items())
    if isinstance(obj, (list, tuple)):
        return type(obj)(cpu_state(v) for v in obj)
    return obj


def load_weights(path: str | Path):
    """A saved state (tensors, dicts, numbers) on the CPU; only plain data is unpickled
    (``weights_only``), so a tampered file cannot run code. Every stage loads its weights here."""
    return torch.load(path, map_location="cpu", weights_only=True)
