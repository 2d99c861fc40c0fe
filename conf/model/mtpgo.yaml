# MTP-GO (Westny et al., T-IV 2023): GRU-GNN encoder/decoder, second-order
# neural-ODE motion model (RK4) with EKF covariances, 8-mode Gaussian mixture.
_target_: trajpred.models.baselines.mtpgo.MTPGO
pred_len: ${horizon.pred_len}
dt: ${horizon.dt}
hidden: 64
n_modes: 8
n_gnn_layers: 1
heads: 1
ode_hidden: 16
ode_layers: 1
u_limit: 10.0
ode_init_gain: 0.01  # the ODE's last layer at 0.01x its init: an untrained model is ~constant velocity
edge_bandwidth: 20.0
dropout: 0.1
p0: 1.0e-5
