# Grasp synthesis and the PyBullet lift test (paper Sec. 3.5, 4.4): per test object, the
# single-handed baseline and ours (both hands on the predicted contacts).
enabled: true
objects_per_category: 10      # the paper: 10 test objects per category (80 in all)
# Table 1's rows: the paper's two (single, ours), then each again with the grasp chosen among the
# optimiser's candidates by perturbed simulated lifts (<method>_checked, study.verify: not the
# paper's protocol, which picks by the analytic metric alone). More methods: force_closure and
# two_slice (Fig. 9 planners), annotation (the human labels, an upper bound).
methods: [single, ours, single_checked, ours_checked]
workers: 2                    # trials side by side in threads, torch on 1 thread each (tasks/grasping.grasp_trials)
mode: separate                # separate = the paper (each hand alone); joint = both hands together
check: false                  # bigrasp predict: choose the grasp by the simulated check (= --check)
study: {}                     # overrides of bigrasp.grasp.study.GraspStudyConfig (opt, lift, q1, ...)
