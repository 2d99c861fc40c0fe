# Real inD download: python run.py data=ind data.raw_dir=/path/to/inD/data
_target_: trajpred.data.datamodule.TrajectoryDataModule
name: ind
source: ind
raw_dir: ${oc.env:IND_DIR,null}  # or set $IND_DIR
simulation: null
recordings: ["18", "19", "20", "21", "22", "23", "24", "25", "26", "27", "28", "29"]
obs_len: 15
pred_len: 25
sample_rate: 5.0
max_neighbours: 10
radius: 50.0
same_direction: false
target_classes: [car]
stride: 50
split_fractions: [0.8, 0.1, 0.1]
split_blocks: 10
split_seed: 1234
batch_size: 128
num_workers: 2
preprocess_workers: 2
cache_dir: ${cache_dir}
