# @package _global_
# experiment=servo_loop: EANT2 by the adaptive rule with fresh_memory on (docs/design.md, "The
# adaptive rule": a child that adds memory searched from scratch), otherwise as
# servo_eant2_adaptive.yaml, on the same seeds 10-14, so that the lever is measured on this
# task family too.
defaults:
  - override /algorithm: eant2_adaptive
variant: loop-adaptive-fresh
budget: 500000
algorithm:
  fresh_memory: true
