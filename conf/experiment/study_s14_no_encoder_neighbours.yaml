# @package _global_
# Model study, step 14 (e, encoder input): step 5 with the graph encoder attending over each agent itself only, so
# no neighbour's motion enters an agent's features (encoder.neighbours=false). On ETH/UCY H8 loses mostly on
# pedestrians who stand (HOTEL, ZARA2: half the test agents): it moves them where Seq2Seq, whose encoder reads the
# agent's own track only, keeps them in place, and commanding the velocity (s9) did not stop the drift.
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
  nll_trains_mean: true
  nll_beta: 0.0
  warmup_trains_cov: false
  warmup_loss: l2
  mode_point_weight: 0.0
table: study
row: s14_no_encoder_neighbours
label: + the graph encoder without neighbours (each agent attends to itself)
