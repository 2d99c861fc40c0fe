# @package _global_
# Table 2, row H6: mixed Mamba encoder, graph decoder, koopman dynamics.
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: koopman
table: table2
row: H6
label: H6
