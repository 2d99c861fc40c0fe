# @package _global_
# Model study, step 1 (a + e): translation-invariant state frame and encoder inputs.
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: ssm
model:
  relative_state: true
encoder:
  relative: true
table: study
row: s1_invariant
label: + invariant frame and inputs
