# @package _global_
# Model study, step 24 (d, f): s22 and s23 together on top of the defaults (step 14): the rollout's memory
# widened (64 control channels, a 48-wide decoder context) and β-NLL (β = 0.5). s22 won the roundabout's ADE
# (1.006 ± 0.020 against Seq2Seq's 1.041) and tied its FDE; s23 took the highway from 0.291 to 0.282.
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
  nll_beta: 0.5
  warmup_trains_cov: false
  warmup_loss: l2
  mode_point_weight: 0.0
table: study
row: s24_memory_beta_nll
label: "+ 64 control channels, a 48-wide decoder context and β-NLL (β = 0.5)"
