# EANT2 by the adaptive rule (eant2.adaptive.AdaptiveParams; docs/design.md, "The adaptive rule"):
# the paper's loop (conf/algorithm/eant2.yaml: every key there means the same here) with a budget
# that follows progress. One setting for every task; an experiment preset changes only its scale
# (generations, population, the CMA-ES cap), as it does for the paper's rule.
name: eant2_adaptive
generations: 15
population_size: 30
children_per_individual: 2
max_copies: 1
max_similar: 2
similarity: hidden_neurons
initial_inputs: null
# minimal (the paper's start) | memory (one hidden neuron reading every input and itself: a
# user's option for tasks that need memory, reported apart from the from-minimal result)
initial_structure: minimal
# one CMA-ES run per child (the paper: 2)
cma_runs_per_child: 1
cma_max_iterations: 500
cma_std_tol: 5.0e-05
cma_popsize: null
cma_sigma0: 0.5
cma_pycma_stops: true
exploit_population: false
cma_engine: pycma
cma_updatecovwait: null
# the levers (each off alone: race_iterations null, continue_improving false, inherit false,
# step_sizes uniform, mutation_add_memory 0, mutation_subnetwork_input_sd 0)
# racing: a new structure's first run is this many iterations; only one that beats its parent
# (by more than race_margin of the parent's magnitude) runs on to cma_max_iterations
race_iterations: 10
race_margin: 0.0
# the schedule: a run stops when its best fitness gains at most cma_stagnation_tol of its
# magnitude over cma_stagnation_iterations iterations; one stopped by the cap instead was still
# improving, and its individual is run on next generation instead of spawning children
continue_improving: true
cma_stagnation_iterations: 20
cma_stagnation_tol: 0.001
# inheritance: a child's run starts from its parent's final search distribution on the weights
# they share (step sizes at least inherit_min_std), sigma0 on its new genes
inherit: true
inherit_runs: 1
# a child's runs after its first inherit_runs start from the parent's weights with this sigma
wide_sigma: 1.0
inherit_min_std: 0.05
# uniform (sigma0 on every weight) | scaled (without inheritance: an inherited weight's step size
# step_relative times its magnitude, at least inherit_min_std)
step_sizes: uniform
step_relative: 0.2
# restarts (off: 0): per generation, that many of the best individuals not run on get a fresh
# CMA-ES run on their own structure (zero weights, sigma0 on every weight) beside their children
restarts: 0
# fresh_memory (off): a child with more recurrent connections than its parent (new memory) is
# searched from scratch (zero weights, sigma0 on every weight, a full run) instead of raced
fresh_memory: false
# structural mutation: the paper's four operators, and on episodic tasks recurrent connections
# and memory neurons (a hidden neuron reading its own last output); off on a one-step task
mutation_add_subnetwork: 0.25
mutation_add_connection: 0.25
mutation_remove_connection: 0.25
mutation_add_bias: 0.25
mutation_add_recurrent: 0.2
mutation_add_memory: 0.25
mutation_subnetwork_input_fraction: 0.5
# a new neuron's input weights ~ N(0, sd^2 / k), its output weight 0: its child computes the
# parent's function without starting at the saddle of all-zero weights
mutation_subnetwork_input_sd: 1.0
mutation_remove_keeps_bias: false
hidden_activation: tanh
output_activation: identity
