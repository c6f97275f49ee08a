# experiment=quick, algorithm=eant2: 8 exploration generations of a population of 10 with
# CMA-ES capped at 200 iterations (the paper: 15 generations, 30 individuals, 500 iterations);
# about 2-3 minutes a seed on one core.
generations: 8
population_size: 10
cma_max_iterations: 200
