# @package _global_
# Experiment C (evaluation): every finished rpl_seen_shapes run on the unseen cylinder.
#   python -m rmpl.eval experiment=generalize_unseen
defaults:
  - rpl_seen_shapes
  - _self_
name: generalize_unseen
eval_of: rpl_seen_shapes
env:
  obstacle_shapes: [cylinder]
