# Graph encoder -> GRU (not the paper's: its Mamba model replaced, an ablation of the
# sequence model against the recurrent encoders of Seq2Seq and GNN-RNN; model study s27).
_target_: trajpred.models.encoders.GraphGRUEncoder
_partial_: true
hidden: 32
n_layers: 1
heads: 4
relative: true  # as the Mamba encoders' defaults
zero_head: false
dense_attention: true
neighbours: false
read_heading: true
history_skip: 8  # a zero-initialised linear path from the last 8 steps' scaled kinematics to the output, beside the sequence model (model study s32, 3 seeds: sim_round 1.009 -> 0.988, ETH/UCY on a new place 0.530 -> 0.525, level on the highway); 0: the paper
feature_dropout: 0.0  # dropout on the sequence model's last-step features before the head, in training (model study s34-s36, 3 seeds: 0.25 takes ETH/UCY on a new place 0.525 -> 0.520 and the highway 0.287 -> 0.280, the roundabout 0.988 -> 1.016; no rate better everywhere); 0: the paper
