# @package _global_
# Baseline5: no iterative learning (S is never replaced by B).
variant: baseline5
train:
  bspn:
    iterative: false
