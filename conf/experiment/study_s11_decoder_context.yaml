# @package _global_
# Model study, step 11 (d, architecture): on top of step 5, the encoder infers a 48-wide per-agent context
# beside u_0 and the decoder's MLP(u) reads [u || c] at every step. With 16 control channels that also drive
# the dynamics and pass a contracting A3, the rollout forgets the history; Seq2Seq's decoder keeps 2 x 64 LSTM
# numbers. s10 widens u instead (its memory then also drives the dynamics and the process noise).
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
  control_dim: 16
  n_modes: 1
  agent_frame: false
  infer_start_velocity: false
encoder:
  neighbours: true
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
row: s11_decoder_context
label: + a 48-wide encoder context read by the decoder at every step
