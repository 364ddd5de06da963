# The rows of docs/results.md, in one place (python -m rmpl.report results; rmpl/report/results.py).
# Per table: `experiment` names whose default perception the recommended rows get (from conf/),
# `curves` the rows whose runs' validation success is drawn over env steps and wall-clock, `bars`
# outcome bars for a table without parts, `text` a paragraph on what the rows say (written by
# hand when a row changes; it names no number the table does not show),
# `parts` the columns of a row's split (B: obstacle counts, read from each trial's num_obstacles;
# C: shapes, one eval file per part). Per row: `train` and `eval`, the commands that make it (a
# Hydra multirun trains every seed of a cell into sweeps/EXPERIMENT/OVERRIDES,seed=N; rmpl.eval
# writes eval.json into outputs/eval/NAME/OVERRIDES and a copy eval_NAME,SETTINGS.json beside each
# checkpoint it evaluated; on the test scenes it keeps both in docs/data/, rmpl/archive.py), and
# `files`, the globs of those files under docs/data/ (runs/EXPERIMENT/OVERRIDES/eval_*.json for a
# run's copy, eval/NAME/OVERRIDES/eval.json for a floor; per part where the parts are files). A
# copy beside a checkpoint counts that checkpoint's trials only. `paper`: the paper's
# numbers (%); `not_run`: why a row without files was not run (docs/protocol.md). Prior
# measurements (before the protocol): prior.yaml.
tables:
  - id: A
    title: "A: one obstacle, RPL and VL (paper Sec. V-A)"
    experiment: rpl_single
    curves: [recipe_paper_rpl, recipe_paper_vl, recommended_rpl, recommended_vl]  # the paper's Fig. 3
    text: >-
      Under the protocol the privileged-state row and the floors are measured: the RMPflow baseline
      alone collides on most test scenes, and the oracle (the collision leaf on the true obstacles)
      solves every one. With the obstacles' true state in place of the image, the recommended recipe
      solves every test scene too, on each of its three seeds at the protocol's 100k steps, so with
      privileged state learning closes the whole gap the baseline leaves. From the image, the
      recommended method's five seeds solve 86, 90, 92, 63 and 90% of the test scenes (the paper:
      84 +- 6%); seed 3's validation success fell from 85% to 65% over its last evaluations, and the
      protocol deploys the final checkpoint, so most of the spread between seeds is that seed. All
      five stay below the recipe's 100% with privileged state and the oracle's 100%: that gap is
      what perception costs here. On the same perception with no learning (the set CNN every seed
      deploys), the classical collision leaf does better: 95% on the same scenes, so on A the
      learned residual does not beat the classical floor. Without the RMPflow baseline (VL, the
      same recipe and perception) the first four seeds solve 21, 20, 28 and 14% and stop near the
      goal on another 19, 8, 12 and 16% (the paper's VL: 39 +- 27%, close to their success + near goal): most of
      their failures time out short of the goal rather than collide, so building the residual on
      RMPflow (RPL) is worth most of A's success here. The paper's method as written
      (`recipe=paper`, RPL on the unsupervised VAE's latent) solves no test scene on any of its
      three seeds, and none passed 20% in a validation evaluation either, so by the protocol it
      stays at three seeds and B and C do not run it: 74, 70 and 51% of the trials end at the
      horizon, most far from the goal (median 0.62, 0.80 and 0.67 m), and 26, 30 and 49% collide
      (the hand and forearm, links 4-7), the retreat the reward-alone study below diagnoses. Its
      VL (`recipe=paper` without the baseline) solves none either, on any of its three seeds: 78,
      51 and 82% time out (median 0.72, 0.58 and 0.66 m from the goal) and 22, 49 and 18% collide.
      The recommended VL's seed 4 waits for its run (the commands below).
      The pretraining each image row reads is on its compute line. The prior rows are
      the research log's, on other scenes, and say what to expect, not what was measured here. The
      paper's method from the reward alone is in its own table below.
    rows:
      - {id: paper_rpl, label: "paper, RPL", paper: {success: 84, std: 6, seeds: 5}}
      - {id: paper_vl, label: "paper, VL", paper: {success: 39, std: 27, seeds: 5}}
      - id: recipe_paper_rpl
        label: "`recipe=paper`, RPL"
        train: python -m rmpl.train experiment=rpl_single,vl_single recipe=paper seed=0..2
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100
        files: runs/rpl_single/recipe=paper,seed=*/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: recipe_paper_vl
        label: "`recipe=paper`, VL"
        train: python -m rmpl.train experiment=rpl_single,vl_single recipe=paper seed=0..2
        eval: python -m rmpl.eval experiment=vl_single eval.scenes=test eval.trials=100
        files: runs/vl_single/recipe=paper,seed=*/eval_vl_single,eval.scenes=test,eval.trials=100.json
      - id: recommended_rpl
        label: "recommended, RPL"
        train: python -m rmpl.train experiment=rpl_single,vl_single seed=0..4
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100
        files: runs/rpl_single/seed=*/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: recommended_vl
        label: "recommended, VL"
        train: python -m rmpl.train experiment=rpl_single,vl_single seed=0..4
        eval: python -m rmpl.eval experiment=vl_single eval.scenes=test eval.trials=100
        files: runs/vl_single/seed=*/eval_vl_single,eval.scenes=test,eval.trials=100.json
      - id: state_rpl
        label: "`obs=state`, RPL"
        train: python -m rmpl.train experiment=rpl_single obs=state seed=0..2
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100
        files: runs/rpl_single/obs=state,seed=*/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: floor_zero
        label: "floor: zero residual (RMPflow alone)"
        eval: python -m rmpl.eval experiment=rpl_single policy=zero eval.scenes=test eval.trials=100
        files: eval/rpl_single/eval.scenes=test,eval.trials=100,policy=zero/eval.json
      - id: floor_leaf
        label: "floor: collision leaf on the recommended perception"
        eval: python -m rmpl.eval experiment=rpl_single policy=zero eval.collision_leaf=perceived eval.scenes=test eval.trials=100 run=sweeps/rpl_single/seed=0
        files: runs/rpl_single/seed=*/eval_rpl_single,eval.collision_leaf=perceived,eval.scenes=test,eval.trials=100,policy=zero.json
      - id: floor_oracle
        label: "floor: oracle (leaf on the true obstacles)"
        eval: python -m rmpl.eval experiment=rpl_single policy=oracle eval.scenes=test eval.trials=100
        files: eval/rpl_single/eval.scenes=test,eval.trials=100,policy=oracle/eval.json


  - id: R
    title: "From reward alone: TD3 + PER without a teacher (A, privileged state, 300k; docs/method.md)"
    experiment: rpl_single
    curves: [paper, reward, boost, offset, bound, nstep, explore]
    bars: true
    text: >-
      The paper's configuration (#0) learns nothing in 300k steps on any of its three seeds: no
      test trial succeeds, most end at the horizon short of the goal and the rest collide
      (docs/method.md has the diagnosis); its seed 0, trained again after its files were lost, gives the
      same result. The five non-teacher changes together (#1) learn part of A from the reward alone,
      with a wide spread between seeds. One change at a time, only n-step returns (#5) learns at
      all: on its three seeds about as much as the five together, with a wider spread, while the
      near-goal boost, no offset, action bound 1 and the exploration schedule stay at zero on every
      seed run so far (seeds 0-2 of the boost and of no offset, seeds 0 and 1 of the action bound
      and the exploration schedule). Both
      stay far below the teacher recipe (table A's `obs=state` row) and the oracle floor, and far
      from the study's 80% stop. #7 ("what helps, together") is #5 itself. Of #8-#10, one change
      each on #5 chosen on validation (docs/protocol.md), the first seeds of #8 (PER's beta
      annealed to 1), #9 (learning rate 3e-4) and #10 (PER alpha 0.4) reach 29, 39 and 18%,
      within #5's spread between seeds and far from 80%; their other seeds and the rows short of
      three seeds wait for their runs.
    rows:
      - id: paper
        label: "#0 the paper, Appendix A.2: `recipe=paper`"
        train: python -m rmpl.train experiment=rpl_single recipe=paper obs=state trainer.total_steps=300000 seed=0..2
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100 run=DIR
        files: runs/rpl_single/obs=state,recipe=paper,seed=*,trainer.total_steps=300000/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: reward
        label: "#1 #2-#6 together: `recipe=reward`"
        train: python -m rmpl.train experiment=rpl_single recipe=reward obs=state trainer.total_steps=300000 seed=0..2
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100 run=DIR
        files: runs/rpl_single/obs=state,recipe=reward,seed=*,trainer.total_steps=300000/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: boost
        label: "#2 near-goal boost: `rmp.baseline_near_boost=10`"
        train: python -m rmpl.train experiment=rpl_single recipe=paper rmp.baseline_near_boost=10 obs=state trainer.total_steps=300000 seed=0..2
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100 run=DIR
        files: runs/rpl_single/obs=state,recipe=paper,rmp.baseline_near_boost=10,seed=*,trainer.total_steps=300000/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: offset
        label: "#3 no +0.75 reward offset: `env.dist_offset=0`"
        train: python -m rmpl.train experiment=rpl_single recipe=paper env.dist_offset=0 obs=state trainer.total_steps=300000 seed=0..2
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100 run=DIR
        files: runs/rpl_single/env.dist_offset=0,obs=state,recipe=paper,seed=*,trainer.total_steps=300000/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: bound
        label: "#4 action bound 1: `rmp.action_scale=1`"
        train: python -m rmpl.train experiment=rpl_single recipe=paper rmp.action_scale=1 obs=state trainer.total_steps=300000 seed=0..2
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100 run=DIR
        files: runs/rpl_single/obs=state,recipe=paper,rmp.action_scale=1,seed=*,trainer.total_steps=300000/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: nstep
        label: "#5 n = 3: `algo.n_step=3`"
        train: python -m rmpl.train experiment=rpl_single recipe=paper algo.n_step=3 obs=state trainer.total_steps=300000 seed=0..2
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100 run=DIR
        files: runs/rpl_single/algo.n_step=3,obs=state,recipe=paper,seed=*,trainer.total_steps=300000/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: explore
        label: "#6 exploration 0.3 -> 0.1 over 50k: `algo.sigma_*`"
        train: python -m rmpl.train experiment=rpl_single recipe=paper algo.sigma_init=0.3 algo.sigma_end=0.1 algo.sigma_anneal_steps=50000 obs=state trainer.total_steps=300000 seed=0..2
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100 run=DIR
        files: runs/rpl_single/algo.sigma_anneal_steps=50000,algo.sigma_end=0.1,algo.sigma_init=0.3,obs=state,recipe=paper,seed=*,trainer.total_steps=300000/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: beta
        label: "#8 on #5: PER beta annealed to 1: `algo.beta_end=1.0`"
        train: python -m rmpl.train experiment=rpl_single recipe=paper algo.n_step=3 algo.beta_end=1.0 algo.beta_anneal_steps=300000 obs=state trainer.total_steps=300000 seed=0..2
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100 run=DIR
        files: runs/rpl_single/algo.beta_anneal_steps=300000,algo.beta_end=1.0,algo.n_step=3,obs=state,recipe=paper,seed=*,trainer.total_steps=300000/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: lr
        label: "#9 on #5: learning rate 3e-4: `algo.lr=0.0003`"
        train: python -m rmpl.train experiment=rpl_single recipe=paper algo.n_step=3 algo.lr=0.0003 obs=state trainer.total_steps=300000 seed=0..2
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100 run=DIR
        files: runs/rpl_single/algo.lr=0.0003,algo.n_step=3,obs=state,recipe=paper,seed=*,trainer.total_steps=300000/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: alpha
        label: "#10 on #5: PER alpha 0.4: `algo.alpha=0.4`"
        train: python -m rmpl.train experiment=rpl_single recipe=paper algo.n_step=3 algo.alpha=0.4 obs=state trainer.total_steps=300000 seed=0..2
        eval: python -m rmpl.eval experiment=rpl_single eval.scenes=test eval.trials=100 run=DIR
        files: runs/rpl_single/algo.alpha=0.4,algo.n_step=3,obs=state,recipe=paper,seed=*,trainer.total_steps=300000/eval_rpl_single,eval.scenes=test,eval.trials=100.json
      - id: floor_zero
        label: "floor: zero residual (RMPflow alone)"
        eval: python -m rmpl.eval experiment=rpl_single policy=zero eval.scenes=test eval.trials=100
        files: eval/rpl_single/eval.scenes=test,eval.trials=100,policy=zero/eval.json

  - id: B
    title: "B: trained on 3 obstacles, evaluated on 1, 2 and 3 (paper Sec. V-B)"
    experiment: rpl_multi
    parts: {by: num_obstacles, values: [1, 2, 3]}
    text: >-
      Under the protocol only the floors are measured so far: the RMPflow baseline alone fails on almost
      every test scene with two or three obstacles, the oracle succeeds on almost all. The paper's
      method with images is not run here: by the protocol it runs on B only if it learns A, and it
      solved no test scene of A. The recommended rows, and the paper's configuration from the
      reward alone at 1M steps, wait for their runs.
    rows:
      - id: paper
        label: paper
        paper:
          1: {success: 66, near_goal: 30, failure: 4, seeds: 5, trials: 50}
          2: {success: 54, near_goal: 44, failure: 2, seeds: 5, trials: 50}
          3: {success: 72, near_goal: 22, failure: 6, seeds: 5, trials: 50}
      - id: recipe_paper
        label: "`recipe=paper`"
        train: python -m rmpl.train experiment=rpl_multi recipe=paper seed=0..2
        not_run: "the paper's method did not learn A (0% on its three RPL seeds, table A; docs/protocol.md); from the reward alone: docs/method.md"
        eval: python -m rmpl.eval experiment=generalize_counts eval.scenes=test eval.trials=100
        files: runs/rpl_multi/recipe=paper,seed=*/eval_generalize_counts,eval.scenes=test,eval.trials=100.json
      - id: recommended
        label: recommended
        train: python -m rmpl.train experiment=rpl_multi seed=0..4
        eval: python -m rmpl.eval experiment=generalize_counts eval.scenes=test eval.trials=100
        files: runs/rpl_multi/seed=*/eval_generalize_counts,eval.scenes=test,eval.trials=100.json
      - id: state
        label: "`obs=state`"
        train: python -m rmpl.train experiment=rpl_multi obs=state seed=0..2
        eval: python -m rmpl.eval experiment=generalize_counts eval.scenes=test eval.trials=100
        files: runs/rpl_multi/obs=state,seed=*/eval_generalize_counts,eval.scenes=test,eval.trials=100.json
      - id: reward_paper_state
        label: "reward alone: `recipe=paper obs=state`, 1M (docs/method.md)"
        train: python -m rmpl.train experiment=rpl_multi recipe=paper obs=state trainer.total_steps=1000000 seed=0..2
        eval: python -m rmpl.eval experiment=generalize_counts eval.scenes=test eval.trials=100 run=DIR
        files: runs/rpl_multi/obs=state,recipe=paper,seed=*,trainer.total_steps=1000000/eval_generalize_counts,eval.scenes=test,eval.trials=100.json
      - id: floor_zero
        label: "floor: zero residual"
        eval: python -m rmpl.eval experiment=generalize_counts policy=zero eval.scenes=test eval.trials=100
        files: eval/generalize_counts/eval.scenes=test,eval.trials=100,policy=zero/eval.json
      - id: floor_leaf
        label: "floor: collision leaf on the recommended perception"
        eval: python -m rmpl.eval experiment=generalize_counts policy=zero eval.collision_leaf=perceived eval.scenes=test eval.trials=100 run=sweeps/rpl_multi/seed=0
        files: runs/rpl_multi/seed=*/eval_generalize_counts,eval.collision_leaf=perceived,eval.scenes=test,eval.trials=100,policy=zero.json
      - id: floor_oracle
        label: "floor: oracle"
        eval: python -m rmpl.eval experiment=generalize_counts policy=oracle eval.scenes=test eval.trials=100
        files: eval/generalize_counts/eval.scenes=test,eval.trials=100,policy=oracle/eval.json

  - id: C
    title: "C: trained on cuboids and spheres, evaluated on them and on the unseen cylinder (paper Sec. V-C)"
    experiment: rpl_seen_shapes
    parts: {by: files, values: [seen shapes, cylinder]}
    text: >-
      Under the protocol the privileged-state row and the floors are measured: the RMPflow baseline
      alone fails on almost every scene of either shape set, the oracle succeeds on almost all, the
      cylinder included. With the obstacles' true state, the recommended recipe trained on cuboids
      and spheres does as well as the oracle on both, on each of its three seeds, the unseen cylinder
      included: with privileged state the shape does not have to be learned. Whether the image
      perception generalises to the cylinder is what the recommended image rows will say; they wait
      for their runs. The paper's method with images is not run on C, as on B: it did not learn A.
    rows:
      - id: paper
        label: paper
        paper: {cylinder: {success: 72, seeds: 5, trials: 50}}
      - id: recipe_paper
        label: "`recipe=paper`"
        train: python -m rmpl.train experiment=rpl_seen_shapes recipe=paper seed=0..2
        not_run: "the paper's method did not learn A (0% on its three RPL seeds, table A; docs/protocol.md); from the reward alone: docs/method.md"
        eval: [python -m rmpl.eval experiment=rpl_seen_shapes eval.scenes=test eval.trials=100, python -m rmpl.eval experiment=generalize_unseen eval.scenes=test eval.trials=100]
        files:
          seen shapes: runs/rpl_seen_shapes/recipe=paper,seed=*/eval_rpl_seen_shapes,eval.scenes=test,eval.trials=100.json
          cylinder: runs/rpl_seen_shapes/recipe=paper,seed=*/eval_generalize_unseen,eval.scenes=test,eval.trials=100.json
      - id: recommended
        label: recommended
        train: python -m rmpl.train experiment=rpl_seen_shapes seed=0..4
        eval: [python -m rmpl.eval experiment=rpl_seen_shapes eval.scenes=test eval.trials=100, python -m rmpl.eval experiment=generalize_unseen eval.scenes=test eval.trials=100]
        files:
          seen shapes: runs/rpl_seen_shapes/seed=*/eval_rpl_seen_shapes,eval.scenes=test,eval.trials=100.json
          cylinder: runs/rpl_seen_shapes/seed=*/eval_generalize_unseen,eval.scenes=test,eval.trials=100.json
      - id: state
        label: "`obs=state`"
        train: python -m rmpl.train experiment=rpl_seen_shapes obs=state seed=0..2
        eval: [python -m rmpl.eval experiment=rpl_seen_shapes eval.scenes=test eval.trials=100, python -m rmpl.eval experiment=generalize_unseen eval.scenes=test eval.trials=100]
        files:
          seen shapes: runs/rpl_seen_shapes/obs=state,seed=*/eval_rpl_seen_shapes,eval.scenes=test,eval.trials=100.json
          cylinder: runs/rpl_seen_shapes/obs=state,seed=*/eval_generalize_unseen,eval.scenes=test,eval.trials=100.json
      - id: floor_zero
        label: "floor: zero residual"
        eval: [python -m rmpl.eval experiment=rpl_seen_shapes policy=zero eval.scenes=test eval.trials=100, python -m rmpl.eval experiment=generalize_unseen policy=zero eval.scenes=test eval.trials=100]
        files:
          seen shapes: eval/rpl_seen_shapes/eval.scenes=test,eval.trials=100,policy=zero/eval.json
          cylinder: eval/generalize_unseen/eval.scenes=test,eval.trials=100,policy=zero/eval.json
      - id: floor_leaf
        label: "floor: collision leaf on the recommended perception"
        eval: [python -m rmpl.eval experiment=rpl_seen_shapes policy=zero eval.collision_leaf=perceived eval.scenes=test eval.trials=100 run=sweeps/rpl_seen_shapes/seed=0, python -m rmpl.eval experiment=generalize_unseen policy=zero eval.collision_leaf=perceived eval.scenes=test eval.trials=100 run=sweeps/rpl_seen_shapes/seed=0]
        files:
          seen shapes: runs/rpl_seen_shapes/seed=*/eval_rpl_seen_shapes,eval.collision_leaf=perceived,eval.scenes=test,eval.trials=100,policy=zero.json
          cylinder: runs/rpl_seen_shapes/seed=*/eval_generalize_unseen,eval.collision_leaf=perceived,eval.scenes=test,eval.trials=100,policy=zero.json
      - id: floor_oracle
        label: "floor: oracle"
        eval: [python -m rmpl.eval experiment=rpl_seen_shapes policy=oracle eval.scenes=test eval.trials=100, python -m rmpl.eval experiment=generalize_unseen policy=oracle eval.scenes=test eval.trials=100]
        files:
          seen shapes: eval/rpl_seen_shapes/eval.scenes=test,eval.trials=100,policy=oracle/eval.json
          cylinder: eval/generalize_unseen/eval.scenes=test,eval.trials=100,policy=oracle/eval.json
