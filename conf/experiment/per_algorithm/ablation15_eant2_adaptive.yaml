# experiment=ablation15, algorithm=eant2_adaptive: generations that never bind before the budget
# (conf/run/ablation_adaptive_rule.yaml: the paper-rule runs' evaluations at generation 15).
generations: 100000
