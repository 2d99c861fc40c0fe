# highD-like highway simulated with SUMO (the embedded default, no licence needed).
_target_: trajpred.data.datamodule.TrajectoryDataModule
name: sim_highway
source: highd
raw_dir: null
simulation: {scene: highway, num_recordings: 4, duration_s: 300.0, seed: 1234}
recordings: null
obs_len: 10
pred_len: 25
sample_rate: 5.0
max_neighbours: 10
radius: 300.0
same_direction: true
target_classes: [car, truck]
stride: 12
keep_stride: 100
split_fractions: [0.8, 0.1, 0.1]
split_blocks: 10
split_seed: 1234
batch_size: 128
num_workers: 0
preprocess_workers: 2
cache_dir: ${cache_dir}
