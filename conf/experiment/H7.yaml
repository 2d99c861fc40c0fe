# @package _global_
# Table 2, row H7: single Mamba encoder, nograph decoder, koopman dynamics.
defaults:
  - override /model: proposed
  - override /encoder: single
  - override /decoder: nograph
  - override /dynamics: koopman
table: table2
row: H7
label: H7
