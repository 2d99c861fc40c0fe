# @package _global_
# Model study, step 0: the paper's formulation as written (the proposed H8 defaults before the study).
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: ssm
table: study
row: s0_paper
label: H8 as in the paper
