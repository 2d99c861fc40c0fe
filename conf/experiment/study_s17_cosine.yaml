# @package _global_
# Model study, step 17 (g, schedule): the defaults (step 14) with the learning rate decayed along a cosine to 0 over
# the run's epochs instead of x0.9 a epoch. At `quick` H8 trails Seq2Seq on the roundabout's late horizon and closes
# the gap with twice the epochs, so how far a fixed budget converges decides that row; ref_seq2seq_cosine gives
# Seq2Seq the same schedule.
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: ssm
  - override /scheduler: cosine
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
  nll_trains_mean: true
  nll_beta: 0.0
  warmup_trains_cov: false
  warmup_loss: l2
  mode_point_weight: 0.0
table: study
row: s17_cosine
label: + cosine learning-rate decay (on the defaults)
