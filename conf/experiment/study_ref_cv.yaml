# @package _global_
# Model study reference row: constant velocity.
defaults:
  - override /model: cv
table: study
row: ref_cv
label: CV (reference)
