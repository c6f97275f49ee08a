# @package _global_
# experiment=paper, NEAT at the smaller population the paper tried (30).
defaults:
  - override /algorithm: neat
variant: pop30
algorithm:
  pop_size: 30
