# Simulated crowd for single-hand saliency (Lau et al. 2016 style pairwise choices + rank fit).
n_workers: 30
