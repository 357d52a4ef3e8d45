"""bigrasp.experiments: train and evaluate one configuration end to end without an orchestrator
(so a Dask worker can run it), with a per-stage file cache; the ablation/study helpers."""
from bigrasp.experiments.core import train_and_evaluate
from bigrasp.experiments.overlay import deep_merge, diff_flat, set_flat, with_seed
from bigrasp.experiments.stage_cache import StageCache
from bigrasp.experiments.summary import summarise_rows

__all__ = ["StageCache", "deep_merge", "diff_flat", "set_flat", "summarise_rows", "train_and_evaluate", "with_seed"]
