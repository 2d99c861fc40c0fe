# Control evolution without graph information (eq. 14, no GNN term).
_target_: trajpred.models.control_decoder.NoGraphControlDecoder
_partial_: true
stable: true  # rho(A3) <= 1 and bounded g by construction; false: the paper's free A3
