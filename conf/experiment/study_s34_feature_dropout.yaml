# @package _global_
# Model study, step 34 (regularisation, beyond the paper): s32 (the defaults) with dropout 0.25 on the Mamba
# model's last-step features before the output head (encoder.feature_dropout=0.25; Trajectron++'s rate on its LSTM
# encodings), in training only. Validated on a new place, every Mamba step's ETH/UCY error rises after the first
# epoch (the kept checkpoints are warm-up ones) while a GRU's flattens at a lower rate: the Mamba features fit the
# training places. The skip from the recent motion is not dropped, so the control leans on that linear path where
# the Mamba features do not carry; on the vehicles it must keep s32's lead.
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
  expand: 4
  history_skip: 8
  feature_dropout: 0.25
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
row: s34_feature_dropout
label: + dropout 0.25 on the Mamba model's last-step features before the head (on s32)
