# @package _global_
# Model study, step 18 (beyond the paper): the defaults (step 14) with 3 modes. The encoder infers 3 initial controls
# and their probabilities, each is evolved and rolled out with its own EKF: a Gaussian mixture, trained as MTP-GO is
# (winner-takes-all warm-up, then the per-step mixture NLL) and scored on its most probable mode. H8's remaining
# losses are where the future splits (a HOTEL pedestrian stands or walks on, a roundabout exit), and our MTP-GO, the
# row ahead of it on ETH/UCY, is the one that models that with modes.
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
  n_modes: 3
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
row: s18_modes
label: + 3 modes (a Gaussian mixture, MTP-GO's objective; beyond the paper)
