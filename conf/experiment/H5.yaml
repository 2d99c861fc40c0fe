# @package _global_
# Table 2, row H5: single Mamba encoder, nograph decoder, ssm dynamics.
defaults:
  - override /model: proposed
  - override /encoder: single
  - override /decoder: nograph
  - override /dynamics: ssm
table: table2
row: H5
label: H5
