# @package _global_
# Table 2, row H3: mixed Mamba encoder, nograph decoder, koopman dynamics.
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: nograph
  - override /dynamics: koopman
table: table2
row: H3
label: H3
