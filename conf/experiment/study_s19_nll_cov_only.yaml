# @package _global_
# Model study, step 19 (f, loss): the defaults (step 14) with the NLL training the covariance only, so the mean is
# fitted by ADE alone (step 6 did this on step 5, at the short `sweep` preset only). A Gaussian NLL weighs each
# step's error by its inverse covariance, which grows along the horizon: beside ADE it moves the mean's effort to
# the first steps, where H8 already beats Seq2Seq, and away from the roundabout's late horizon, where it loses
# (Seq2Seq trains on ADE alone).
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: ssm
# Every study knob is set here, so a step does not change with the defaults.
model:
  relative_state: true
  comoving: false
  context_dim: 0
  control_dim: 16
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
row: s19_nll_cov_only
label: + the NLL trains the covariance only, on the defaults (mean by ADE)
