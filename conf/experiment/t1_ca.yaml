# @package _global_
# Table 1 row: CA.
defaults:
  - override /model: ca
table: table1
row: ca
label: CA
