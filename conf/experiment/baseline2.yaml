# @package _global_
# Baseline2: only the right-hand points' saliency corresponding vectors as ground truth.
variant: baseline2
train:
  bspn:
    gt_vectors: right_only
