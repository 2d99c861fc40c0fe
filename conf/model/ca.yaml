_target_: trajpred.models.baselines.kinematic.ConstantAcceleration
pred_len: ${data.pred_len}
dt: ${tp.div:1.0,${data.sample_rate}}
