trials: 50                 # the paper evaluates 50 trials
seed: 1000000              # first evaluation scene seed; training never uses seeds >= 1e6
obstacle_counts: null      # e.g. [1, 2, 3]: evaluate on each count (generalize_counts)
video: false               # also write an MP4/GIF per trial from the side camera
obstacle_noise: 0.0        # m: a state policy reads obstacle positions off by N(0, s^2) per episode
                           # (a diagnostic: what a perception error of that size costs; rmpl/obs.py)
readout: latent            # latent | first | truth | truth_repeat | truth_ordered | padded | padded_first | set_cnn: a policy trained with obs.readout=true reads the simulator's
                           # goal and obstacle positions instead of the readout's (a diagnostic:
                           # what perfect position perception would be worth; rmpl/vision/readout.py),
                           # or (first) the readout of the episode's first image, held (static scenes);
                           # truth_repeat | truth_ordered: truth with each empty slot a copy of a present
                           # obstacle (cycling | keeping the slots' order; truth leaves them at 0);
                           # padded: z's readout refitted on 1..n obstacles with such copies as the
                           # empty slots' labels (no phantom slots on fewer obstacles; not the paper's);
                           # padded_first: that padded readout of the episode's first image, held;
                           # set_cnn: a CNN trained on the obstacle set reads the first image, held
                           # (eval.perception; rmpl/vision/set_perception.py; not the paper's)
collision_leaf: none       # none | truth | readout: add the analytic collision-avoidance leaf (rmpl/rmp/collision.py)
                           # to a learned policy's tree, avoiding the simulator's obstacles (truth) or
                           # spheres at the positions its readout reads off z (readout; not the paper's)
perceived_radius: 0.06     # m: the radius of those spheres (the readout gives no size)
clearance_radius: null     # m: a policy trained with obs.obstacle_features=clearance and a readout
                           # measures its clearance to spheres of this radius at the readout's
                           # positions (a deployment margin for the readout's error; null: the
                           # training run's obs.clearance_radius; not the paper's)
depth_margin: 0.0          # m: each sphere at a perceived position (the clearance features' and the
                           # readout leaf's) becomes a row of spheres along the front camera's ray,
                           # +-depth_margin about it: a deployment margin for the perception's depth
                           # error (rmpl/vision/readout.py PerceivedObstacles; not the paper's)
depth_side: both           # both | near: the depth margin's row on both sides of the perceived position,
                           # or only towards the camera (a perception that reads obstacles too deep)
perception:                # eval.readout=set_cnn's CNN (cached in outputs/perception; made when missing)
  scenes: 40000            # scenes of 1..K obstacles in its collection, one start image each
  epochs: 10
  seed: 1                  # its collection's scenes (make_stack seeds 10 s + n; eval scenes are >= 1e6)
  init: fresh              # its conv stack's start: fresh weights, or vae (the run's VAE encoder, then
                           # fine-tuned; the collection is shared)
