# @package _global_
# Model study, step 30 (e, ablation): s26 (the Mamba encoder, the NLL off the mean) without the decoder's graph
# (decoder=nograph): s29 with the paper's Mamba encoder in place of the GRU. Validated on a new place, s29 (the GRU)
# was level with Seq2Seq once the decoder's graph was gone; this step tells whether the encoder still matters then.
defaults:
  - override /model: proposed
  - override /encoder: mixed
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
  nll_trains_mean: false
  nll_beta: 0.0
  warmup_trains_cov: false
  warmup_loss: l2
  mode_point_weight: 0.0
table: study
row: s30_nograph_nll_cov_only
label: s26 without the decoder's graph (the Mamba encoder; no neighbour enters the model)
