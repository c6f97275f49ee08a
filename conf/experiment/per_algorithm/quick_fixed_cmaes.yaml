# experiment=quick, algorithm=fixed_cmaes: 500,000 evaluations (a guess at EANT2's quick budget),
# runs capped at 2,000 iterations so that the budget buys four IPOP runs (populations 17 .. 136);
# the remaining steps repeat the last metrics. About a minute on one core (seed 0: F -0.120).
generations: 8
max_evaluations: 500000
max_iterations: 2000
