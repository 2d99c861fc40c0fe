# @package _global_
# Model study, step 31 (e, f): s28 with the paper's single-Mamba encoder (encoder=single) in place of the GRU.
# Validated on a new place, both mixed-Mamba steps (s22, s30) trailed both GRU steps (s28, s29) from the first
# predicted step on ETH/UCY (step-1 error 0.0491 / 0.0502 against 0.0467 / 0.0459), while the mixed Mamba made H8
# the best row on the vehicles. This step tells whether the paper's other Mamba encoder, one causal stack
# without the time-reversed branch, reads the present motion as a recurrent cell does.
defaults:
  - override /model: proposed
  - override /encoder: single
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
row: s31_single_nll_cov_only
label: s28 with the paper's single-Mamba encoder in place of the GRU
