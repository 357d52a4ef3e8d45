# Grasp synthesis and the PyBullet lift test (paper Sec. 3.5, 4.4): per test object, the
# single-handed baseline and ours (both hands on the predicted contacts).
enabled: true
objects_per_category: 10      # the paper: 10 test objects per category (80 in all)
# the objects the trials run on: test (Table 1) or val (the validation split, data.val_per_category,
# where every weight and threshold of the grasp stage is chosen; its contacts predicted as the test's)
split: test
# Table 1's rows: the paper's two (single, ours). Opt-in: each again with the grasp chosen among the
# optimiser's candidates by perturbed simulated lifts (single_checked, ours_checked; study.verify:
# not the paper's protocol, which picks by the analytic metric alone, and most of the grasp stage's
# time when on); force_closure and two_slice (Fig. 9 planners); annotation (the human labels).
methods: [single, ours]
workers: 2                    # trials side by side in worker processes, torch on 1 thread each (tasks/grasping.grasp_trials)
mode: separate                # separate = the paper (each hand alone); joint = both hands together
check: false                  # bigrasp predict: choose the grasp by the simulated check (= --check)
# Overrides of bigrasp.grasp.study.GraspStudyConfig (opt, lift, seat, q1, ...). The lift test's
# physics is bigrasp.sim.lift.LiftConfig's defaults, the same for run, predict, the studies and bench.
# Every Table 1 grasp is lifted again lift_repeats times (each hand moved <= 2 mm and turned <= 2
# degrees, the hands loaded in the other order every second time) and once in MuJoCo (cross_sim):
# sim/agreement_rate and sim/cross_sim_agreement. The paper profile repeats 8 times.
study:
  lift_repeats: 4
  cross_sim: true
