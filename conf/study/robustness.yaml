# @package _global_
# Robustness to annotation noise (paper Sec. 4.3, Fig. 7): models trained on the 3:1 disturbed
# annotations with and without L_p (+ refinement at test time), against the clean-annotation model.
# Every arm is tested on the clean test annotations of the base dataset.
study:
  name: robustness
  seeds: [0]
  test_categories: null        # null: every category of the dataset
  arms:
    clean:
      config: {}
    disturbed_full:
      config: {data: {disturbed: true}}
    disturbed_no_lp_no_refinement:
      config: {data: {disturbed: true}, train: {bspn: {use_lp: false}}, inference: {use_refinement: false}}
