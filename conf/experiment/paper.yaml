# @package _global_
# The paper's settings (Siebel, Krause & Sommer 2007, Sec. 4): 5 seeds; EANT2 15 generations,
# NEAT 100,000 (experiment/per_algorithm/paper_<algorithm>.yaml); the fixed-topology ablation
# fixed_cmaes at EANT2's generation-15 budget (set algorithm.max_evaluations from this sweep's
# EANT2 runs: paper_fixed_cmaes.yaml).
tracking:
  experiment_name: paper
hydra:
  sweeper:
    params:
      algorithm: eant2,neat,jacobian,no_move,fixed_cmaes
      seed: range(5)
