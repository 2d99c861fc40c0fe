# @package _global_
# Table 2, row H8 (the full proposed model): mixed Mamba encoder, graph decoder, ssm dynamics.
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: ssm
table: table2
row: H8
label: H8
