# @package _global_
# Model study reference row: Seq2Seq on ADE without the heading feature (model.read_heading=false), the input of
# step s15 given to the baseline, so the two are compared on the same inputs.
defaults:
  - override /model: seq2seq
model:
  read_heading: false
system:
  warmup_loss: l2
table: study
row: ref_seq2seq_no_heading
label: Seq2Seq trained on ADE, without the heading feature (reference)
