# mmTransformer (Liu et al., CVPR 2021): stacked motion-extractor and social
# transformers with K learned trajectory proposals; no map here (no lane transformer).
# Sizes: the authors' released model (6 proposals; the paper's full model uses 36).
_target_: trajpred.models.baselines.mmtransformer.MMTransformer
pred_len: ${horizon.pred_len}
dt: ${horizon.dt}
num_proposals: 6
d_model: 128
d_ff: 256
heads: 2
motion_layers: 2
social_layers: 2
pos_dim: 64
dist_dim: 128
head_hidden: 128
dropout: 0.0
