# @package _global_
# Paper Sec. 4.2 Baseline1: only E1-D3 trained with L_c; test-time saliency carried along the predicted vectors.
variant: baseline1
train:
  bspn:
    variant_vectors_only: true
