_target_: trajpred.models.baselines.kinematic.ConstantVelocity
pred_len: ${horizon.pred_len}
dt: ${horizon.dt}
