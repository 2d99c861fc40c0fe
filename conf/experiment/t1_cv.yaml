# @package _global_
# Table 1 row: CV.
defaults:
  - override /model: cv
table: table1
row: cv
label: CV
