# CS-LSTM (Deo & Trivedi, CVPRW 2018): LSTM encoder, convolutional social pooling on a
# 13 x 3 grid (15 ft x one lane), LSTM decoder with a bivariate Gaussian per step.
_target_: trajpred.models.baselines.cslstm.CSLSTM
pred_len: ${horizon.pred_len}
dt: ${horizon.dt}
input_embedding: 32
encoder_hidden: 64
decoder_hidden: 128
dyn_embedding: 32
conv_channels: 64
conv_3x1_channels: 16
grid_size: [13, 3]
cell_size: [4.57, 3.7]
# highway: grid axes = sample frame (all travel +x); else each agent's heading
same_direction: ${data.same_direction}
offset_scale: 10.0
vel_scale: 10.0
min_std: 0.01
