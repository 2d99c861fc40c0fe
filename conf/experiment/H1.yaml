# @package _global_
# Table 2, row H1: mixed Mamba encoder, nograph decoder, ssm dynamics.
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: nograph
  - override /dynamics: ssm
table: table2
row: H1
label: H1
