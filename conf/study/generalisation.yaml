# @package _global_
# Generalisation to novel objects (paper Sec. 4.3, Fig. 8): trained on mugs only, tested on the
# other seven categories, before and after the physics-aware refinement. The dataset has mug
# training objects and test objects of every category (data.train_categories).
data:
  name: generalisation
  train_categories: [mug]
study:
  name: generalisation
  seeds: [0]
  test_categories: [pot, pan, tool, kitchen_pot, vase, kettle, cad]
  arms:
    after_refinement:
      config: {}
    before_refinement:
      config: {inference: {use_refinement: false}}
