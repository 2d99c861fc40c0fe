# Real inD download: python run.py data=ind data.raw_dir=/path/to/inD/data
# rounD's protocol (same levelX format and windows); inD's recordings and target class.
defaults:
  - round
  - _self_
name: ind
source: ind
raw_dir: ${oc.env:IND_DIR,null}  # or set $IND_DIR
recordings: ["18", "19", "20", "21", "22", "23", "24", "25", "26", "27", "28", "29"]
target_classes: [car]
