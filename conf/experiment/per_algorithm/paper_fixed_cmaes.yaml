# experiment=paper, algorithm=fixed_cmaes: EANT2's budget at generation 15, about 17 minutes a
# seed on one core (~9,000 evaluations/s). 9,314,210 is the v1 reference run's (seed 0); the
# paper sweep must set max_evaluations from its own EANT2 runs (their `evaluations` metric at
# generation 15, mean over seeds), e.g.
#   python -m pipelines.run -m experiment=paper algorithm=fixed_cmaes 'seed=range(5)' \
#     algorithm.max_evaluations=<that figure>
generations: 20
max_evaluations: 9314210
