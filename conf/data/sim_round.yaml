# rounD-like roundabout simulated with SUMO (the embedded default, no licence needed).
_target_: trajpred.data.datamodule.TrajectoryDataModule
name: sim_round
source: round
raw_dir: null
simulation: {scene: roundabout, num_recordings: 4, duration_s: 400.0, seed: 1234}
recordings: null
obs_len: 15
pred_len: 25
sample_rate: 5.0
max_neighbours: 10
radius: 50.0
same_direction: false
target_classes: [car, truck, van]
stride: 25
split_fractions: [0.8, 0.1, 0.1]
split_blocks: 10
split_seed: 1234
batch_size: 128
num_workers: 0
preprocess_workers: 2
cache_dir: ${cache_dir}
