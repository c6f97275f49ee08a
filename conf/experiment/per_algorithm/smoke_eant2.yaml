# experiment=smoke, algorithm=eant2: two tiny generations (seconds).
generations: 2
population_size: 3
children_per_individual: 1
cma_runs_per_child: 1
cma_max_iterations: 10
