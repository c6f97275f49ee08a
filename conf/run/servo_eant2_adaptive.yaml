# @package _global_
# experiment=servo_loop: EANT2 by the adaptive rule trained on the loop (docs/design.md, "The
# adaptive rule"), its one setting (recurrent connections and memory neurons on, as on every
# episodic task), within the fixed topology's 500,000 evaluations. Its seeds are 10-14: no choice
# of the rule was made on them (the rule was set on the pole, seeds 0-9).
defaults:
  - override /algorithm: eant2_adaptive
variant: loop-adaptive
budget: 500000
