# experiment=quick, algorithm=eant2: 5 exploration generations of a population of 10 with
# CMA-ES capped at 100 iterations (the paper: 15 generations, 30 individuals, 500 iterations);
# about 2-3 minutes a seed on one core.
generations: 5
population_size: 10
cma_max_iterations: 100
