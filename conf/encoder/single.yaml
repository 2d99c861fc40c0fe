# Single Mamba: graph attention per step, one Mamba stack, last output -> u0.
_target_: trajpred.models.encoders.SingleMambaEncoder
_partial_: true
hidden: 32
n_layers: 2
heads: 4
d_state: 10
d_conv: 4
expand: 4
relative: true  # translation-invariant inputs (positions relative to the agent's last one, neighbour offsets on edges); false: the paper
zero_head: false  # true: u_0 = 0 at init, the rollout starts as constant velocity (study s2: worse on roundabouts)
dense_attention: true  # attend on dense per-step blocks where each step's graph joins every present pair (same function as the edge list, faster)
neighbours: false  # attend over the agent itself only (model study s14: better than the neighbours of eq. 9-10 on all three datasets, 3 seeds); true: the paper
read_heading: true  # false: leave the heading feature out (data whose heading is derived from the velocity; model study s15)
history_skip: 8  # a zero-initialised linear path from the last 8 steps' scaled kinematics to the output, beside the sequence model (model study s32, 3 seeds: sim_round 1.009 -> 0.988, ETH/UCY on a new place 0.530 -> 0.525, level on the highway); 0: the paper
feature_dropout: 0.0  # dropout on the sequence model's last-step features before the head, in training (model study s34-s36, 3 seeds: 0.25 takes ETH/UCY on a new place 0.525 -> 0.520 and the highway 0.287 -> 0.280, the roundabout 0.988 -> 1.016; no rate better everywhere); 0: the paper
