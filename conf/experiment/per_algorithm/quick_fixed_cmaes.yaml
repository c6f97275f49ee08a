# experiment=quick, algorithm=fixed_cmaes: 500,000 evaluations (an estimate of EANT2's quick
# budget; about 2 minutes on one core), runs capped at 2,000 iterations so that the budget buys
# four IPOP runs (populations 17 .. 136); the remaining steps repeat the last metrics.
generations: 8
max_evaluations: 500000
max_iterations: 2000
