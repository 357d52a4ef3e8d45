"""bigrasp.annotation: the simulated crowd that makes S (single-hand saliency) and L (bimanual labels).

See docs/data.md and paper Sec. 4.1.
"""
from bigrasp.annotation.bimanual import BimanualConfig, BimanualResult, bimanual_labels, vote_labels
from bigrasp.annotation.boxes import OrientedBox
from bigrasp.annotation.coverage import coverage_table, grasp_coverage
from bigrasp.annotation.crowd import Comparisons, CrowdConfig, simulate_comparisons
from bigrasp.annotation.preferences import latent_preference
from bigrasp.annotation.rank_fit import RankFitConfig, SaliencyResult, single_hand_saliency

__all__ = [
    "BimanualConfig", "BimanualResult", "bimanual_labels", "vote_labels", "OrientedBox",
    "coverage_table", "grasp_coverage", "Comparisons", "CrowdConfig", "simulate_comparisons",
    "latent_preference", "RankFitConfig", "SaliencyResult", "single_hand_saliency",
]
