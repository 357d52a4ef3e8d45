# Simulated crowd for single-hand saliency (Lau et al. 2016): workers choose, from pairs of surface
# points, the one they would rather grasp with one hand.
n_workers: 30
comparisons_per_worker: 200
noise_sd: 0.08          # per-choice Thurstone noise on the latent preference
part_weight_sd: 0.05    # per-worker offset of each part's preference
careless_rate: 0.05     # share of coin-flip answers
local_pair_fraction: 0.5
local_k: 16
seed: 0
