# @package _global_
# Model study, step 20 (a, state frame; architecture beyond the paper): the defaults (step 14) run in each agent's
# heading frame (model.agent_frame=true): the encoder reads the agent's history turned into it, the dynamics,
# control and EKF roll out in it, and the decoder's graph turns each edge's offsets into its target's frame. The
# prediction turns with a turned scene whatever the weights, so no direction has to be learned from augmentation:
# on ETH/UCY every H8 protocol carried the training scenes' directions (and their deceleration) into the held-out
# scene, and validation could not see it.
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
row: s20_agent_frame
label: + each agent's heading frame (rotation invariant by construction)
