# @package _global_
# The paper's settings (Siebel, Krause & Sommer 2007, Sec. 4): 5 seeds of every run of conf/run/:
# EANT2 15 generations by the paper's rule (new structure starts at zero weights) and, beside
# it, with our N(0, 1/k) deviation; NEAT 100,000 generations at population 150 and at 30 (the
# paper's two sizes); the fixed-topology ablation fixed_cmaes at EANT2's generation-15 budget
# (set algorithm.max_evaluations from this sweep's EANT2 runs: paper_fixed_cmaes.yaml); the
# Image Jacobian and no movement (experiment/per_algorithm/paper_*.yaml
# hold the per-algorithm sizes). Jobs are listed longest first (NEAT 150, EANT2, NEAT 30), so a
# launcher with 2 workers keeps both cores busy to the end. `make paper` runs this sweep in a
# fixed directory (multirun/paper) with resume=true, so running it again resumes it.
tracking:
  experiment_name: paper
hydra:
  sweeper:
    params:
      run: neat_pop150,eant2_paper_rule,eant2_sd1_deviation,fixed_cmaes,neat_pop30,jacobian,no_move
      seed: range(5)
