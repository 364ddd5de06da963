env:
  num_obstacles: 1
  min_obstacles: null
  obstacle_shapes:
  - cuboid
  - sphere
  - cylinder
  image_size: 64
  shadows: false
  goal_radius: 0.05
  near_goal_radius: 0.07
  success_hold_s: 5.0
  end_on_success: true
  horizon: 400
  control_dt: 0.05
  physics_dt: 0.002
  qdd_max: 10.0
  workspace_low:
  - 0.3
  - -0.4
  - 0.15
  workspace_high:
  - 0.65
  - 0.4
  - 0.6
  start_goal_dist:
  - 0.35
  - 0.75
  start_noise: 0.15
  lateral_noise: 0.03
  obstacle_clearance: 0.04
  goal_clearance: 0.02
  obstacle_motion: none
  obstacle_speed:
  - 0.0
  - 0.0
  reward_collide: -10.0
  reward_goal: 5.0
  dist_slope: -1.6
  dist_offset: 0.75
obs:
  kind: vision
  vae_checkpoint: null
  relative: false
  obstacle_padding: zeros
  obstacle_velocity: false
  readout: false
  readout_train: latent
  readout_noise: 0.0
  actor_latent: true
  critic: same
  obstacle_features: full
  clearance_radius: 0.06
  deploy:
    source: readout
    hold: false
    depth_margin: 0.0
    cnn:
      scenes: 40000
      epochs: 10
      seed: 1
      init: vae
rmp:
  baseline: false
  baseline_kind: paper
  baseline_gain: 4.0
  baseline_damping: 4.0
  baseline_metric: 1.0
  baseline_near_boost: 0.0
  baseline_near_length: 0.1
  action_scale: 3.0
  reactive_metric: 1.0
  reactive_damping: 0.5
  joint_limits: true
  ctrl_cost: 0.05
  collision: false
algo:
  actor_hidden:
  - 100
  - 100
  critic_hidden:
  - 500
  - 500
  lr: 0.001
  lr_critic: 0.001
  batch_size: 64
  gamma: 0.99
  tau: 0.005
  policy_noise: 0.2
  noise_clip: 0.5
  policy_delay: 2
  noise: gaussian
  sigma_init: 0.5
  sigma_end: 0.3
  sigma_anneal_steps: 100000
  replay_size: 300000
  prioritized: true
  alpha: 0.6
  beta: 0.4
  beta_end: null
  beta_anneal_steps: 100000
  n_step: 1
  utd: 1
  update_every: 1
  bc_weight: 0.0
  actor_l2: 0.0
  normalize_q: false
  q_weight_ramp: 0
  update_path: fast
  matmul_precision: ieee
trainer:
  total_steps: 100000
  warmup_steps: 2000
  demo_steps: 0
  demonstrator: oracle
  bc_pretrain_updates: 0
  dagger_rounds: 0
  dagger_steps: null
  bc_batch_size: null
  label_online: false
  critic_warmup_updates: 0
  demo_cap: null
  bc_cap: null
  eval_every: 10000
  eval_episodes: 20
  checkpoint_every: 20
  record_every: 200
  record_eval: true
  progress: false
  extend_from: null
collector:
  num_envs: 1
  backend: parallel
logger:
  backend: csv
vision:
  latent_dim: 16
  beta_max: 1.0
  anneal_steps: 1000
  epochs: 10
  batch_size: 128
  lr: 0.001
  recon_weight: saturation
  weight_scale: 20.0
  weight_threshold: 0.2
  free_bits: 0.0
  num_threads: 1
  dataset_size: 30000
  episode_length: 20
  ou_theta: 0.15
  ou_sigma: 0.6
  label_weight: 0.0
eval:
  trials: 50
  scenes: validation
  seed: null
  obstacle_counts: null
  video: false
  privileged: none
  collision_leaf: none
  perceived_radius: 0.06
  archive: true
name: vl_single
seed: 1
device: cpu
threads: 1
checkpoint: null
run: null
policy: learned
record: false
eval_of: null
