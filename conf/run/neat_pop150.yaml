# @package _global_
# experiment=paper, NEAT at the paper's population of 150 (Sec. 4.1).
defaults:
  - override /algorithm: neat
variant: pop150
algorithm:
  pop_size: 150
