# @package _global_
# A scaled-down reproduction: the whole `make reproduce` sweep (4 algorithms x 3 seeds) takes
# about 4 minutes on 2 cores (measured: 3m50s of sweep and report). Per-algorithm sizes:
# experiment/per_algorithm/quick_<algorithm>.yaml.
tracking:
  experiment_name: quick
hydra:
  sweeper:
    params:
      algorithm: eant2,neat,jacobian,no_move
      seed: range(3)
