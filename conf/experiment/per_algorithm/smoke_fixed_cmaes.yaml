# experiment=smoke, algorithm=fixed_cmaes: three short CMA-ES runs (IPOP populations 17, 34, 68,
# at most 400 iterations each) within 50,000 evaluations: about 5 seconds.
generations: 3
max_evaluations: 50000
max_iterations: 400
