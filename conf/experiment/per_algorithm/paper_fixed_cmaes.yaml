# experiment=paper, algorithm=fixed_cmaes: EANT2's budget at generation 15, about 17 minutes a
# seed on one core (~9,000 evaluations/s). 9,314,210 is the v1 reference run's (seed 0), a
# fallback only: `make paper` sets max_evaluations and hidden from the sweep's own EANT2 runs
# (`python -m pipelines.budget`: their `evaluations` and `best_size` at generation 15, mean
# over the paper-rule seeds), as
#   python -m pipelines.run -m experiment=paper run=fixed_cmaes 'seed=range(5)' \
#     $(python -m pipelines.budget)
generations: 20
max_evaluations: 9314210
