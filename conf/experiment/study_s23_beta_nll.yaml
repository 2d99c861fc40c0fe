# @package _global_
# Model study, step 23 (f, loss): β-NLL (Seitzer et al., 2022) with β = 0.5 on top of the defaults (step 14).
# The NLL's gradient on the mean is Σ^-1 (μ - y) per step, and Σ grows along the horizon: on a trained s5
# (sim_round) it weighs the first step about 45x the last, beside ADE's even weighting. s19 cut the NLL's
# gradient on the mean altogether and traded the roundabout's first second (+45 %) for 1.5 % at its last step;
# β-NLL weights each step's NLL by sg(det Σ)^(β/2), between the two (β = 1: MSE's weighting of the mean).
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
  nll_beta: 0.5
  warmup_trains_cov: false
  warmup_loss: l2
  mode_point_weight: 0.0
table: study
row: s23_beta_nll
label: "+ β-NLL (β = 0.5), each step's NLL weighted by its variance^β"
