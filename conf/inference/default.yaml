# Test time: physics-aware refinement (Sec. 3.4), the hands' contact sets, BCACR threshold (Sec. 4.2).
use_refinement: true     # false: ablation baseline 7
use_correction: true
refine:
  w_r: 0.12
  max_iters: 300
  lr: 0.01
  temperature: 0.02
  reg: 0.1
  patience: 150       # stop a stalled refinement (no better balance for 150 steps); 0 = run to max_iters
  min_delta: 0.0001
  objective: expected_pair   # expected balance of a softmax-drawn pair; soft_pair: balance of the soft pair
  candidates: 64             # expected_pair: top-k points per side
  seed: ${seed}
contacts:
  method: patch        # hand-sized sets around the refined pair, balanced as sets; kmeans: the paper's K-means clusters
  core_radius_m: 0.02  # patch: every surface point within 2 cm (geodesic) of where a hand goes is under it
  reach_m: 0.04        # patch: and that hand's labelled points within 4 cm
  graph_k: 10          # patch: neighbours per point of the geodesic graph
  keep_right: true     # patch: the right hand stays at its most salient point while the left moves; both only if that fails
  balance_off_sides: true  # patch: no balanced pair on BCPN's sides -> keep the right hand, move the left for balance
  tau: 0.5             # kmeans (and the single-hand study's contacts) from here on
  saliency_scale: 2.0
  n_clusters: 3
  n_init: 10
  min_points: 5
  min_separation: 1.0  # a hand BCPN labelled nowhere: contacts at least this far (object radii) from the other's
  seed: ${seed}
tau_c: 0.7
