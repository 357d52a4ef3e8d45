# `bigrasp bench`: performance figures (bigrasp.bench.BenchConfig). `bench.only=[sspn_map,predict]`
# runs a subset of the sections.
only: []
repeats: 3
warmup: 1
n_points: 5000         # points per object (BSPN step, SSPN map, predict)
batch_size: 8          # BSPN training batch
matmul_n: 2048
predict_category: mug
grasp_category: pot    # a two-handed object for the grasp/lift stages
seed: 0
