# @package _global_
# Model study, step 15 (e, encoder input): step 14 without the heading feature (encoder.read_heading=false), for data
# whose heading is derived from the velocity (ETH/UCY). There it repeats the velocity's direction for movers, and for
# an agent that stands it holds the direction it last moved in: the only input that gives a standing agent an
# orientation. Trained H8 pushes standing pedestrians along it (ZARA2: back against it, -0.03 m, where the truth goes
# +0.06 m; turning the heading by pi turns the push), a prior of the training scenes that the held-out scene does not
# share. Without it, a standing agent's inputs carry no direction, so under rotation augmentation its inferred control
# cannot prefer one.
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
  read_heading: false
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
row: s15_no_heading
label: + the encoder without the heading feature (derived from the velocity here)
