# @package _global_
# Beyond the paper (evaluation): the static-trained rpl_single policies on rpl_dynamic's moving
# obstacles (the same scenes as rpl_dynamic's own evaluation).
#   python -m rmpl.eval experiment=eval_static_on_dynamic
defaults:
  - rpl_dynamic
  - _self_
name: eval_static_on_dynamic
eval_of: rpl_single
