# @package _global_
# Baseline7: trained with every loss; no physics-aware refinement at test time.
variant: baseline7
inference:
  use_refinement: false
