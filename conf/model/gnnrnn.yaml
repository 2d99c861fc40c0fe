# GNN-RNN (Mo, Xing & Lv, ITSC 2021): GRU dynamics encoder + two GAT layers over the agents
# at the last observed step, two-layer LSTM decoder; a point predictor (no covariance).
_target_: trajpred.models.baselines.gnnrnn.GNNRNN
pred_len: ${horizon.pred_len}
dt: ${horizon.dt}
input_embedding: 16
encoder_hidden: 32
dyn_embedding: 32
heads: 3
decoder_hidden: 64
decoder_layers: 2
pos_scale: 50.0
vel_scale: 10.0
