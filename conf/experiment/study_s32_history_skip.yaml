# @package _global_
# Model study, step 32 (e, architecture, beyond the paper): s22 (the defaults) with a linear skip from the last 8
# observed steps' scaled kinematics (positions relative to the last one, velocities, accelerations, presence) to
# the encoder's output, beside the Mamba model (encoder.history_skip=8, zero at init). Validated on a new place,
# every mixed-Mamba step trailed the GRU steps from the first predicted step on ETH/UCY (0.0491 against 0.0467 at
# 0.4 s, the same learning rate), a gap in u_0 alone; the Mamba stacks end in LayerNorms, which divide out the
# scale of a small pedestrian's motion, where a GRU's state keeps it. The skip is a path to the present motion
# that passes no norm; on the vehicles it must keep s22's lead.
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
row: s32_history_skip
label: + a linear skip from the last 8 steps' kinematics to the control, beside the Mamba model (on s22)
