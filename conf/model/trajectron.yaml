# Trajectron++ (Salzmann et al., ECCV 2020): LSTM history + attention-combined edge
# encoders, discrete-latent CVAE (N=1, K=25), GRU decoder of Gaussian controls
# integrated through unicycle (vehicles) / single-integrator (pedestrians) dynamics.
# Sizes: the paper's nuScenes configuration.
_target_: trajpred.models.baselines.trajectron.Trajectron
pred_len: ${horizon.pred_len}
dt: ${horizon.dt}
history_hidden: 32
edge_hidden: 32
future_hidden: 32
latent_hidden: 32
dec_hidden: 128
latent_values: 25
num_samples: 100
# "gumbel": one relaxed sample of q per agent (the paper's k=1); "exact": E_q over
# all 25 values (25x the decoder cost: ~4 s instead of ~0.3 s per 64-sample step, 1 thread).
train_latent: gumbel
kl_weight: 100.0
kl_min: 0.07
info_weight: 1.0
rnn_dropout: 0.25
mlp_dropout: 0.1
