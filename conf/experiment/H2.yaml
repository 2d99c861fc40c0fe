# @package _global_
# Table 2, row H2: single Mamba encoder, graph decoder, ssm dynamics.
defaults:
  - override /model: proposed
  - override /encoder: single
  - override /decoder: graph
  - override /dynamics: ssm
table: table2
row: H2
label: H2
