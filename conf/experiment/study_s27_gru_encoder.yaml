# @package _global_
# Model study, step 27 (e): s22 with a GRU where the encoder's Mamba model is (encoder=gru, one layer, the same
# 32 wide). Seq2Seq, GNN-RNN and mmTransformer are each ahead of every H8 variant on ETH/UCY's held-out scenes
# (0.521-0.522 against 0.527-0.543), and Seq2Seq and GNN-RNN read the history with a recurrent encoder: this
# step tells whether the Mamba model is what separates H8 from them.
defaults:
  - override /model: proposed
  - override /encoder: gru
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
row: s27_gru_encoder
label: + a GRU in place of the encoder's Mamba model, on s22
