# @package _global_
# Model study reference row: Seq2Seq trained on ADE with the cosine learning-rate decay of step 17, so the schedule
# is compared with a baseline given the same schedule.
defaults:
  - override /model: seq2seq
  - override /scheduler: cosine
system:
  warmup_loss: l2
table: study
row: ref_seq2seq_cosine
label: Seq2Seq trained on ADE, cosine decay (reference)
