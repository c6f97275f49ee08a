# experiment=servo_loop, algorithm=eant2_adaptive: the paper rule's servo_loop scale (population
# 10, CMA-ES capped at 100 iterations; servo_loop_eant2.yaml) with the adaptive rule's one setting
# (conf/algorithm/eant2_adaptive.yaml). Its generations are cheaper and uneven, so a run is bounded
# by evaluations instead (conf/run/servo_eant2_adaptive.yaml: 500,000, the fixed topology's budget).
generations: 1000
population_size: 10
cma_max_iterations: 100
