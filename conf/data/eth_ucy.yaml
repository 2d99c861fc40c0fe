# ETH/UCY pedestrians, leave one scene out (Social GAN's protocol):
#   python run.py data=eth_ucy data.scene=eth|hotel|univ|zara1|zara2 data.raw_dir=/path/to/eth_ucy
# raw_dir holds one folder per held-out scene with train/ val/ test/ text files.
# 2.5 Hz, 8 observed / 12 predicted steps, a window at every frame, one sample
# per window with every pedestrian present in all 20 frames (windows of >= 2).
_target_: trajpred.data.datamodule.TrajectoryDataModule
name: eth_ucy_${.scene}
source: eth_ucy
raw_dir: ${oc.env:ETH_UCY_DIR,null}  # or set $ETH_UCY_DIR
scene: eth
simulation: null
recordings: null
obs_len: 8
pred_len: 12
sample_rate: 2.5
windows: scene
min_agents: 2
stride: 1
max_neighbours: 10  # unused by scene windows: every agent of the window is a node
radius: 50.0        # unused by scene windows
same_direction: false
target_classes: [pedestrian]
batch_size: 64
num_workers: 0
preprocess_workers: 2
cache_dir: ${cache_dir}
# Random rotation of every training scene: held-out scenes walk in other directions
# than the training scenes (HOTEL mostly along y). Validation and test are never rotated.
augment_rotation: true
rotation_angle_input: false  # true: a training sample's rotation angle is also an input (ctx1; 0 at test), as every ETH/UCY run before 20 Dec 2026 had
# null: validate on the val/ folders (the training scenes' later minutes, Social GAN's protocol).
# auto, eth, hotel, univ or zara: validate on one training location held out whole, so the kept
# checkpoint is the one that transfers to a new place (its own table: it trains on one place fewer).
val_location: null
