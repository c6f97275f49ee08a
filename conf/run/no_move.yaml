# @package _global_
# experiment=paper: no movement (one generation; no variant).
defaults:
  - override /algorithm: no_move
