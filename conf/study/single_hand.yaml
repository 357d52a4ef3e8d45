# @package _global_
# Single-hand saliency comparison (paper Sec. 4.3, Fig. 9): left- and right-hand SSPN trained
# separately and stacked (bigrasp.experiments.single_hand) against our joint prediction.
study:
  name: single_hand
  seeds: [0]
  test_categories: null
  arms:
    joint:
      config: {}
    stacked_single_hand:
      config: {}
      method: stacked_single_hand
