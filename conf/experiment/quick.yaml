# @package _global_
# A scaled-down reproduction: the `make reproduce` sweep (4 algorithms x 3 seeds); the whole
# `make reproduce` takes about 5 minutes from a fresh clone on 2 quiet cores (README).
# Per-algorithm sizes: experiment/per_algorithm/quick_<algorithm>.yaml.
tracking:
  experiment_name: quick
hydra:
  sweeper:
    params:
      algorithm: eant2,neat,jacobian,no_move
      seed: range(3)
