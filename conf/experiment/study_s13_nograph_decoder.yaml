# @package _global_
# Model study, step 13 (e, ablation): step 5 with the control evolution's MLP(s) alone, no GNN over the predicted
# neighbour states (eq. 14 without graph information, Table 2's decoder option). H8 loses the roundabout's late
# horizon; the graph decoder feeds every agent's predicted (hence increasingly wrong) neighbours back into its
# controls, which Seq2Seq's decoder never sees.
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: nograph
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
row: s13_nograph_decoder
label: + the control evolution without the graph (decoder=nograph)
