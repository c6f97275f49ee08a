# @package _global_
# Seconds per run, for tests: a couple of generations of every algorithm.
tracking:
  experiment_name: smoke
save_seconds: 0.0
progress_seconds: 0.0
