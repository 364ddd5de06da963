# RMPflow (docs/rmpflow.md). baseline=true: Residual Policy Learning; false: Vanilla Learning.
baseline: true            # the l2 goal-attractor leaf; true: Residual Policy Learning | false: Vanilla Learning
baseline_kind: paper      # paper: f = -k d - w d_dot, M = I | soft: RMP2/Lula soft-normalised attractor
baseline_gain: 4.0        # k (paper attractor); null: the kind's default
baseline_damping: 4.0     # w
baseline_metric: 1.0      # scale of M_b
baseline_near_boost: 0.0  # g_b: M_b *= 1 + g_b exp(-|d|^2 / 2 l_g^2) near the goal (paper: 0)
baseline_near_length: 0.1 # l_g (m)
action_scale: 3.0         # rad/s^2 per unit of the policy's action (paper-like bound)
reactive_metric: 1.0      # scale of M_r
reactive_damping: 0.5     # w_r (docs/rmpflow.md)
joint_limits: true        # the l3 joint-limit barrier leaf (false: its scale 0, the leaf off)
ctrl_cost: 0.05           # r_ctrl = -ctrl_cost * ||a||
# Analytic collision-avoidance leaf (rmpl/rmp/collision.py, docs/rmpflow.md): a classical oracle
# that reads the privileged obstacle state; off for the paper's setting.
collision: false
# collision_metric: 10.0    # scale of the barrier metric
# collision_radius: 0.1     # m: no influence beyond this distance (after braking)
# collision_gain: 2.0       # m/s^2: repulsion gain * exp(-x / collision_length)
# collision_length: 0.02    # m
# collision_damping: 4.0    # s^-1 on the approach speed
