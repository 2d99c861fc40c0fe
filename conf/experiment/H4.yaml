# @package _global_
# Table 2, row H4: single Mamba encoder, graph decoder, koopman dynamics.
defaults:
  - override /model: proposed
  - override /encoder: single
  - override /decoder: graph
  - override /dynamics: koopman
table: table2
row: H4
label: H4
