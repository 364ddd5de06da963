# Measurements made before the protocol (docs/protocol.md) with the configurations of commit
# 8aa7a3b that the rows of rows.yaml reproduce by name; docs/results.md shows each under its row as
# "prior (commit 8aa7a3b, not under the protocol)". They were evaluated on the scenes of that time
# (eval.seed 1e6, 3e6, 7e6), not on the protocol's test range. Rates in %; `per_seed`: one rate per
# seed; `perception`: the run's perception in today's names (a row whose experiment now defaults to
# another perception shows it). `old`: what it was called then; the research log at 8aa7a3b
# (docs/results.md) has the commands, the per-seed tables and what else was tried.
commit: 8aa7a3b
rows:
  - {table: A, row: recommended_rpl, perception: readout, old: rpl_single_readout_truth, steps: 100k,
     per_seed: [80, 88, 88, 80, 84], trials: 250, note: 50 scenes per seed}
  - {table: A, row: recommended_rpl, perception: readout, old: rpl_single_readout_truth, steps: 200k,
     per_seed: [90, 98, 92, 92, 88], trials: 250, note: 50 scenes per seed}
  - {table: A, row: state_rpl, perception: readout, old: rpl_single_state, steps: 100k,
     per_seed: [100, 100, 94], near_goal: 0.7, failure: 1.3, trials: 150}
  - {table: A, row: floor_zero, old: rpl_single_state policy=zero, success: 8, near_goal: 0,
     failure: 92, trials: 50}
  - {table: A, row: floor_leaf, perception: readout, old: "rpl_single_head policy=oracle eval.collision_leaf=readout",
     success: 90, trials: 50, seeds: 1, note: the VAE and readout of the 200k runs}
  - {table: A, row: floor_oracle, old: rpl_single_state policy=oracle, success: 100, near_goal: 0,
     failure: 0, trials: 50}
  - {table: B, row: recommended, perception: set_cnn, old: "rpl_multi_readout_truth_clearance eval.readout=set_cnn",
     steps: 200k, note: "the set CNN from fresh weights (now: init vae)",
     parts: {1: {per_seed: [95.33, 97.33, 96.0], near_goal: 0.9, failure: 2.9, trials: 450},
             2: {per_seed: [97.33, 94.67, 98.67], near_goal: 0.0, failure: 3.1, trials: 450},
             3: {per_seed: [96.0, 96.0, 99.33], near_goal: 0.0, failure: 2.9, trials: 450}}}
  - {table: B, row: state, perception: set_cnn, old: rpl_multi_clearance_state, steps: 100k,
     parts: {1: {per_seed: [100, 100, 98, 100], near_goal: 0, failure: 0.5, trials: 200},
             2: {per_seed: [98, 100, 100, 100], near_goal: 0, failure: 0.5, trials: 200},
             3: {per_seed: [100, 98, 98, 100], near_goal: 0, failure: 1.0, trials: 200}}}
  - {table: B, row: floor_zero, old: generalize_counts_state policy=zero,
     parts: {1: {success: 8, near_goal: 0, failure: 92, trials: 50},
             2: {success: 0, near_goal: 0, failure: 100, trials: 50},
             3: {success: 0, near_goal: 0, failure: 100, trials: 50}}}
  - {table: B, row: floor_leaf, perception: set_cnn, old: "generalize_counts_readout_clearance policy=oracle eval.readout=set_cnn eval.collision_leaf=readout",
     note: "the set CNN from fresh weights", seeds: 1,
     parts: {1: {success: 100, near_goal: 0, failure: 0, trials: 100},
             2: {success: 98, near_goal: 1, failure: 1, trials: 100},
             3: {success: 98, near_goal: 1, failure: 1, trials: 100}}}
  - {table: B, row: floor_oracle, old: generalize_counts_state policy=oracle,
     parts: {1: {success: 100, near_goal: 0, failure: 0, trials: 50},
             2: {success: 94, near_goal: 6, failure: 0, trials: 50},
             3: {success: 100, near_goal: 0, failure: 0, trials: 50}}}
  - {table: C, row: recommended, perception: set_cnn, old: "rpl_seen_shapes_readout_truth_clearance eval.readout=set_cnn eval.perception.init=vae",
     steps: 200k, parts: {cylinder: {per_seed: [96, 93, 91, 92, 89], trials: 500}}}
  - {table: C, row: floor_zero, old: generalize_unseen_state policy=zero,
     parts: {cylinder: {success: 2, near_goal: 0, failure: 98, trials: 50}}}
  - {table: C, row: floor_leaf, perception: set_cnn, old: "generalize_unseen_readout_clearance policy=oracle eval.readout=set_cnn eval.perception.init=vae eval.collision_leaf=readout",
     seeds: 1, parts: {cylinder: {success: 96, near_goal: 0, failure: 4, trials: 100}}}
  - {table: C, row: floor_oracle, old: generalize_unseen_state policy=oracle,
     parts: {cylinder: {success: 96, near_goal: 4, failure: 0, trials: 50}}}
# Rows measured under the protocol, on its test scenes, at commit f9e357d, before git kept a run's
# result files (docs/data/README.md): the run folders were lost with the machine that made them.
# docs/results.md shows each under its row as "measured at commit f9e357d, files lost", with the
# numbers that commit's docs/results.md gave: per outcome [pooled rate, scene-clustered standard
# error, per-seed sample std (null: one seed)] in %; `collided` (% of trials) and
# `best_validation` (mean best periodic validation success, %) for the compact table; `compute`:
# that page's training-compute line. Rerunning the row's command (deterministic on CPU) gives the
# files back; the entry then stays as the check that the rerun reproduced it.
lost:
  commit: f9e357d
  rows:
    - {table: R, row: paper, seeds: 3, trials: 300, success: [0, 0, 0], near_goal: [0, 0, 0],
       failure: [100, 0, 0], success_near_goal: [0, 0, 0], collided: 38, best_validation: 0,
       compute: "3 run(s): 2.7 core-hours of CPU time, 4.8 h wall-clock in all; CPU not recorded"}
    - {table: R, row: reward, seeds: 3, trials: 300, success: [31.3, 2.7, 10.6],
       near_goal: [10.3, 1.6, 5.9], failure: [58.3, 2.9, 5.0], success_near_goal: [41.7, 2.9, 5.0],
       collided: 45, best_validation: 45,
       compute: "3 run(s): 2.5 core-hours of CPU time, 3.6 h wall-clock in all; AMD EPYC (2 logical CPUs, cpu); 2 run(s): CPU not recorded"}
    - {table: R, row: boost, seeds: 1, trials: 100, success: [0, 0, null], near_goal: [0, 0, null],
       failure: [100, 0, null], success_near_goal: [0, 0, null], collided: 30, best_validation: 0,
       compute: "1 run(s): 0.6 core-hours of CPU time, 0.7 h wall-clock in all; AMD EPYC (2 logical CPUs, cpu)"}
    - {table: R, row: offset, seeds: 1, trials: 100, success: [0, 0, null], near_goal: [0, 0, null],
       failure: [100, 0, null], success_near_goal: [0, 0, null], collided: 76, best_validation: 0,
       compute: "1 run(s): 0.9 core-hours of CPU time, 1.0 h wall-clock in all; AMD EPYC (2 logical CPUs, cpu)"}
