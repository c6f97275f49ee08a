# @package _global_
# The paper's settings (Siebel, Krause & Sommer 2007, Sec. 4): 5 seeds; EANT2 15 generations,
# NEAT 100,000 (experiment/per_algorithm/paper_<algorithm>.yaml).
tracking:
  experiment_name: paper
hydra:
  sweeper:
    params:
      algorithm: eant2,neat,jacobian,no_move
      seed: range(5)
