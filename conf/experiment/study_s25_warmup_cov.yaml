# @package _global_
# Model study, step 25 (f, loss): the defaults (s22) with a warm-up that also fits the covariance, by the NLL of
# the detached mean. On ETH/UCY the first NLL epoch raised s22's validation ADE in all 15 runs (HOTEL seed 0:
# 0.451 -> 0.468), and 9 of the 15 checkpoints kept were warm-up ones, whose covariance was never trained (ETH
# ANLL 3.3); s19, whose NLL never reaches the mean, had no such jump. The untrained covariance scales the NLL's
# first gradient on the mean by its initial value, not by the errors; fitted first, it does not.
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
  nll_beta: 0.0
  warmup_trains_cov: true
  warmup_loss: l2
  mode_point_weight: 0.0
table: study
row: s25_warmup_cov
label: + the warm-up also fits the covariance (NLL of the detached mean), on s22
