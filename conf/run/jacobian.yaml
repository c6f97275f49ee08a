# @package _global_
# experiment=paper: the undamped Image-Jacobian step (one generation; no variant).
defaults:
  - override /algorithm: jacobian
