# Simulated bimanual annotators (paper Sec. 4.1: 30 users, one box per hand).
n_users: 30
