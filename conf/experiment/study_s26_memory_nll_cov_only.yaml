# @package _global_
# Model study, step 26 (d, f): s19 on the defaults (s22): the NLL trains the covariance only, ADE the mean. On
# ETH/UCY the first NLL epoch raised s22's validation ADE in all 15 runs and s19's in 6 of 15 (s25: not a start-up
# shock of the covariance); s19 and s22 were the two best ETH/UCY H8 rows (0.528 each), not combined. s19 lost on
# the vehicles (roundabout 1.054 against s14's 1.040).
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
  nll_trains_mean: false
  nll_beta: 0.0
  warmup_trains_cov: false
  warmup_loss: l2
  mode_point_weight: 0.0
table: study
row: s26_memory_nll_cov_only
label: + the NLL trains the covariance only, on s22 (s19 + s22)
