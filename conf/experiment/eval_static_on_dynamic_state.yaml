# @package _global_
# Beyond the paper (issue #8), evaluation: the static-trained rpl_single_state policy on rpl_dynamic_state's
# moving obstacles (the same env and eval scenes as rpl_dynamic_state's own evaluation).
#   python -m rmpl.eval experiment=eval_static_on_dynamic_state
defaults:
  - rpl_dynamic_state
  - _self_
name: eval_static_on_dynamic_state
eval_of: rpl_single_state
