# An exponential moving average of the weights (Polyak averaging), updated after every optimiser step:
# validation, the kept checkpoint and the test use the average, training steps the raw weights.
# The default for every trainable row alike (CV/CA fit nothing to average); averaging=none turns it off.
_target_: trajpred.lit.averaging.EMAWeights
# Per optimiser step: 0.95 averages over about the last 20 steps (quick's ETH/UCY epoch is ~40 steps,
# the highway's 85, the roundabout's 187), short enough for an early epoch's checkpoint to be an average.
decay: 0.95
update_every_n_steps: 1
update_starting_at_step: null
update_starting_at_epoch: null
# The model's buffers are constants (input scales, index masks, some of them bool, which an average
# cannot lerp): only the parameters are averaged.
use_buffers: false
