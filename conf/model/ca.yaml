_target_: trajpred.models.baselines.kinematic.ConstantAcceleration
pred_len: ${horizon.pred_len}
dt: ${horizon.dt}
