# highD-like highway simulated with SUMO (the embedded default, no licence needed): highD's protocol,
# with what differs for the simulated recordings.
defaults:
  - highd
  - _self_
name: sim_highway
raw_dir: null
simulation: {scene: highway, num_recordings: 4, duration_s: 300.0, seed: 1234}
recordings: null
keep_stride: 100
num_workers: 0
