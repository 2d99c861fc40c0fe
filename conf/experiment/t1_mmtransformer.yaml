# @package _global_
# Table 1 row: mmTransformer.
defaults:
  - override /model: mmtransformer
table: table1
row: mmtransformer
label: mmTransformer
# A transformer wants a lower learning rate than the shared 2e-3 (see the model's docstring); experiments
# come after the preset, so this holds under every preset.
system:
  optimizer:
    lr: 5e-4
