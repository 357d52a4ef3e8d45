# Simulated bimanual annotators (paper Sec. 4.1): each user marks one oriented box per hand.
n_users: 30
vote_threshold: 0.3     # a point is labelled when >= ceil(0.3 * users) marked it for that hand
box_jitter: 0.25
size_jitter: 0.15
angle_jitter_deg: 10.0
alt_spot_rate: 0.15     # users who pick another plausible spot
hand_half_size: [0.05, 0.035, 0.025]
max_box_fraction: 0.4
disturbed_ratio: 3.0    # the paper's 3:1 disturbed:accurate users (data.disturbed=true)
seed: 0
