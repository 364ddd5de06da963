# @package _global_
# Beyond the paper (issue #8), evaluation: the static-trained rpl_single policy on rpl_dynamic's
# moving obstacles (the same env and eval scenes as rpl_dynamic's own evaluation).
#   python -m rmpl.eval experiment=eval_static_on_dynamic
defaults:
  - rpl_dynamic
  - _self_
name: eval_static_on_dynamic
eval_of: rpl_single
