# @package _global_
# The full model: every loss, iterative learning, refinement at test time.
variant: full
