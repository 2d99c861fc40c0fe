# S-LSTM (Table 1): Social LSTM (Alahi et al., CVPR 2016), 8x8 social pooling grid, bivariate Gaussian output.
_target_: trajpred.models.baselines.slstm.SocialLSTM
pred_len: ${horizon.pred_len}
dt: ${horizon.dt}
embedding: 64
hidden: 128
grid_size: 8
cell_size: 4.0
