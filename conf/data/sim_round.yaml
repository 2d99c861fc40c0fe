# rounD-like roundabout simulated with SUMO (the embedded default, no licence needed): rounD's protocol,
# with what differs for the simulated recordings.
defaults:
  - round
  - _self_
name: sim_round
raw_dir: null
simulation: {scene: roundabout, num_recordings: 4, duration_s: 400.0, seed: 1234}
recordings: null
stride: 25
num_workers: 0
