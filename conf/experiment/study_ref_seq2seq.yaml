# @package _global_
# Model study reference row: Seq2Seq, the strongest learned baseline on the default data.
defaults:
  - override /model: seq2seq
table: study
row: ref_seq2seq
label: Seq2Seq (reference)
