# @package _global_
# Model study, step 10 (d): 64 control channels instead of 16 on top of the defaults (step 14; registered on step 5
# until it was first run, 18 Dec 2026). The control is the rollout's only memory (Seq2Seq's decoder carries a
# 2 x 64 LSTM state), and H8 loses to Seq2Seq at the end of the roundabout's horizon while it wins its first half
# (python -m trajpred.runs.horizon).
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
row: s10_control_64
label: + 64 control channels (the rollout's memory)
