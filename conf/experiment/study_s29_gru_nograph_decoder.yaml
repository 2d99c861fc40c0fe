# @package _global_
# Model study, step 29 (e, ablation): s28 with the control evolution's MLP alone, no GNN over the predicted
# neighbour states (decoder=nograph, Table 2's decoder option). With s28's encoder reading each agent alone
# (encoder.neighbours=false), the decoder's graph is the only place neighbours enter; validated on a new place,
# this step tells whether that graph is what transfers worse than Seq2Seq, which never sees a neighbour.
defaults:
  - override /model: proposed
  - override /encoder: gru
  - override /decoder: nograph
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
  nll_trains_mean: false
  nll_beta: 0.0
  warmup_trains_cov: false
  warmup_loss: l2
  mode_point_weight: 0.0
table: study
row: s29_gru_nograph_decoder
label: s28 without the decoder's graph (no neighbour enters the model)
