# @package _global_
# Model study, step 22 (d): s10 and s11 together on top of the defaults (step 14): 64 control channels and a
# 48-wide encoder context the decoder reads at every step. Each alone helped on the vehicles (s10: roundabout
# ADE 1.020, FDE 3.045 against Seq2Seq's 1.041 / 3.008; s11 on step 5: FDE 3.140 -> 3.107), and what is left
# of the roundabout's gap is the late horizon, where the rollout's memory is what both widen.
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: ssm
# Every study knob is set here, so a step does not change with the defaults.
model:
  relative_state: true
  comoving: false
  context_dim: 48
  control_dim: 64
  n_modes: 1
  agent_frame: false
  infer_start_velocity: false
encoder:
  neighbours: false
  read_heading: true
  relative: true
  zero_head: false
  history_skip: 0
  feature_dropout: 0.0
  expand: 4
dynamics:
  structure: kinematic
  integrator: euler
  damping_init: null
  max_turn_rate: null
decoder:
  stable: true
system:
  point_weight: 1.0
  nll_trains_mean: true
  nll_beta: 0.0
  warmup_trains_cov: false
  warmup_loss: l2
  mode_point_weight: 0.0
table: study
row: s22_control_64_context
label: + 64 control channels and a 48-wide decoder context (the rollout's memory, both)
