# INTERACTION dataset: python run.py data=interaction data.raw_dir=/path/to/recorded_trackfiles
# 10 Hz -> 5 Hz, 3 s observed / 5 s predicted; stride in native (10 Hz) frames.
_target_: trajpred.data.datamodule.TrajectoryDataModule
name: interaction
source: interaction
raw_dir: ${oc.env:INTERACTION_DIR,null}  # or set $INTERACTION_DIR
simulation: null
recordings: null
obs_len: 15
pred_len: 25
sample_rate: 5.0
max_neighbours: 10
radius: 50.0
same_direction: false
target_classes: [car, truck]
stride: 20
split_fractions: [0.8, 0.1, 0.1]
split_blocks: 10
split_seed: 1234
batch_size: 128
num_workers: 2
preprocess_workers: 2
cache_dir: ${cache_dir}
