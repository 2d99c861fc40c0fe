# Control evolution with graph information (eq. 14), GNN over the last observed graph.
_target_: trajpred.models.control_decoder.GraphControlDecoder
_partial_: true
stable: true  # rho(A3) <= 1 and bounded g by construction; false: the paper's free A3
dense_attention: true  # attend on dense per-sample blocks where the last graph is complete (same function as the edge list, faster)
