# Seq2Seq (Table 1): LSTM encoder-decoder over each agent's own history, no interaction, point predictor.
_target_: trajpred.models.baselines.seq2seq.Seq2Seq
pred_len: ${horizon.pred_len}
dt: ${horizon.dt}
hidden: 64
embedding: 64
read_heading: true  # false: leave the heading feature out (data whose heading is derived from the velocity; model study s15)
