# Real rounD download: python run.py data=round data.raw_dir=/path/to/rounD/data
_target_: trajpred.data.datamodule.TrajectoryDataModule
name: round
source: round
raw_dir: ${oc.env:ROUND_DIR,null}  # or set $ROUND_DIR
simulation: null
recordings: ["09", "10", "11", "12", "13", "15", "16", "17", "18", "19", "20", "21", "22", "23"]
obs_len: 15
pred_len: 25
sample_rate: 5.0
max_neighbours: 10
radius: 50.0
same_direction: false
target_classes: [car, truck, van]
stride: 50
split_fractions: [0.8, 0.1, 0.1]
split_blocks: 10
split_seed: 1234
batch_size: 128
num_workers: 2
preprocess_workers: 2
cache_dir: ${cache_dir}
