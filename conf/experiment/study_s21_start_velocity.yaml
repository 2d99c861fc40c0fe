# @package _global_
# Model study, step 21 (a/e, the start state; beyond the paper): step 20 with the encoder also inferring a
# correction of the last observed velocity the rollout starts from (model.infer_start_velocity=true), a learned
# filter of the measured start. The contract's velocity is a finite difference of positions; on ETH/UCY half of
# HOTEL's test pedestrians stand, and their velocity is noise that every row extrapolates (a zero prediction gives
# them ADE 0.044, CV 0.103, Seq2Seq 0.109, H8 0.131): the Euler step moves the first position by dt v whatever the
# control, and a control that cancels v must be inferred and switched off again by the control evolution.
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
  agent_frame: true
  infer_start_velocity: true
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
row: s21_start_velocity
label: + the start velocity inferred (a learned filter of the measured one), in the agent frame
