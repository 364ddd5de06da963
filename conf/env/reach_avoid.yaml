# The reach-avoid scene (docs/env.md). Every key maps 1:1 onto rmpl.env.TaskConfig.
num_obstacles: 1             # obstacles per episode, 0..3 (the most with min_obstacles)
min_obstacles: null          # null: always num_obstacles; n: a count drawn per episode from n..num_obstacles
obstacle_shapes: [cuboid, sphere, cylinder] # each obstacle's shape is drawn uniformly from these: cuboid | sphere | cylinder
image_size: 64               # the paper uses 128; 64 is the default for speed
shadows: false               # cast shadows from the overhead light (a depth cue; ~2 ms more per frame)
goal_radius: 0.05            # m; r_goal is paid inside it
near_goal_radius: 0.07       # m; the paper's "near goal" (~7 cm)
success_hold_s: 5.0          # s inside the goal radius for a success (the paper's 5 s)
end_on_success: true         # end (truncate, not terminate) the episode once success is met
horizon: 400                 # steps per episode (the paper's max episode steps)
control_dt: 0.05             # s per policy step (20 Hz)
physics_dt: 0.002            # s per MuJoCo step; computed-torque control runs at this rate
qdd_max: 10.0               # rad/s^2: commanded joint accelerations are clipped to +-qdd_max
workspace_low: [0.30, -0.40, 0.15] # m, lower (x, y, z) corner of the box goals are drawn from (robot base at the origin)
workspace_high: [0.65, 0.40, 0.60] # m, upper (x, y, z) corner of that box
start_goal_dist: [0.35, 0.75] # m, [min, max] distance from the hand's start position to the goal
start_noise: 0.15            # rad, uniform noise on the home posture
lateral_noise: 0.03          # m, obstacle offset from the start-goal segment
obstacle_clearance: 0.04     # m, min robot-obstacle distance at reset
goal_clearance: 0.02         # m, min gap between the goal radius and any obstacle
obstacle_motion: none        # none | linear | random_walk
obstacle_speed: [0.0, 0.0]   # m/s range for moving obstacles
reward_collide: -10.0        # r_collide on a robot-obstacle contact, which terminates the episode (the paper's -10)
reward_goal: 5.0             # r_goal per step with the hand inside goal_radius (the paper's +5)
dist_slope: -1.6             # r_dist = dist_slope * d + dist_offset, d the hand-goal distance in m (the paper's -1.6)
dist_offset: 0.75            # the constant of r_dist (the paper's +0.75; recipe=teacher sets 0)
