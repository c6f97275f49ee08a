# @package _global_
# experiment=ablation15: EANT2 by the adaptive rule (docs/design.md, "The adaptive rule"), its one
# setting at the paper's scale (population 30, CMA-ES capped at 500 iterations), within the
# paper-rule runs' evaluations at generation 15 (reports/reference/budget.json), so that it is
# compared at the paper rule's evaluation budget. Seeds 10-14 (pipelines/study/catalog.py): none
# of the rule's choices was made on them.
defaults:
  - override /algorithm: eant2_adaptive
variant: adaptive-rule
budget: 9633147
