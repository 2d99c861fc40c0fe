# @package _global_
# Table 1 row: Proposed algorithm.
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: ssm
table: table1
row: proposed
label: Proposed algorithm
