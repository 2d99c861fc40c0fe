# Real highD download: python run.py data=highd data.raw_dir=/path/to/highD/data
_target_: trajpred.data.datamodule.TrajectoryDataModule
name: highd
source: highd
raw_dir: ${oc.env:HIGHD_DIR,null}  # or set $HIGHD_DIR
simulation: null
recordings: null  # all of 01-60
obs_len: 10
pred_len: 25
sample_rate: 5.0
max_neighbours: 10
radius: 300.0
same_direction: true
target_classes: [car, truck]
stride: 12
keep_stride: 250
split_fractions: [0.8, 0.1, 0.1]
split_blocks: 10
split_seed: 1234
batch_size: 128
num_workers: 2
preprocess_workers: 2
cache_dir: ${cache_dir}
