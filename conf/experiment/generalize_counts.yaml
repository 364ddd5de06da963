# @package _global_
# Experiment B (evaluation): every finished rpl_multi run on 1, 2 and 3 obstacles.
#   python -m rmpl.eval experiment=generalize_counts
defaults:
  - rpl_multi
  - _self_
name: generalize_counts
eval_of: rpl_multi
eval:
  obstacle_counts: [1, 2, 3]
