# @package _global_
# Model study, step 2 (+ c): kinematic damped A and stable control evolution on top of step 1,
# and u_0 = 0 at init (the rollout starts as constant velocity, like the learned baselines).
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: ssm
model:
  relative_state: true
encoder:
  relative: true
  zero_head: true
dynamics:
  structure: kinematic
decoder:
  stable: true
table: study
row: s2_stable
label: + stable by construction, CV start
