trials: 50                 # trials per run (per obstacle count with obstacle_counts)
scenes: validation         # validation (scene seeds 5e6 + i) | test (9e6 + i: a final number only, docs/protocol.md)
seed: null                 # first scene seed; null: from scenes
obstacle_counts: null      # e.g. [1, 2, 3]: evaluate on each count (generalize_counts)
video: false               # also write an MP4 per trial from the side camera
privileged: none           # none | positions | leaf: a diagnostic handing the policy privileged
                           # information (the simulator's positions instead of its perception's; the
                           # collision leaf on the true obstacles); never the run's canonical evaluation
collision_leaf: none       # none | perceived: add the analytic collision leaf on the obstacles the run
                           # perceives (a hybrid; with policy=zero the classical floor on that perception)
perceived_radius: 0.06     # m, the perceived obstacles' radius for that leaf
archive: true              # a test-scene evaluation (eval.scenes=test) also copies its runs' result
                           # files, or its eval.json, into docs/data/ (tracked: the results page's data)
