# Grasp synthesis and the PyBullet lift test (paper Sec. 3.5, 4.4): per test object, the
# single-handed baseline and ours (both hands on the predicted contacts).
enabled: true
objects_per_category: 10      # the paper: 10 test objects per category (80 in all)
methods: [single, ours]       # + force_closure, two_slice (Fig. 9 planners), annotation (upper bound)
workers: 2                    # trials side by side in threads, torch on 1 thread each (tasks/grasping.grasp_trials)
mode: separate                # separate = the paper (each hand alone); joint = both hands together
study: {}                     # overrides of bigrasp.grasp.study.GraspStudyConfig (opt, lift, q1, ...)
