# The paper's model: graph + Mamba encoder -> control-evolution decoder ->
# SSM / Koopman dynamics with an EKF. Parts come from the encoder, decoder and
# dynamics groups.
_target_: trajpred.models.proposed.ProposedModel
encoder: ${encoder}
decoder: ${decoder}
dynamics: ${dynamics}
pred_len: ${horizon.pred_len}
dt: ${horizon.dt}
control_dim: 64  # model study s22 (21 Dec 2026; 16 before): d_u, which the paper leaves open
relative_state: true  # dynamics on the state relative to the last observed position; false: the paper
comoving: false  # true: dynamics in the frame moving with the last observed velocity (damping relaxes towards constant velocity)
context_dim: 48  # > 0: the encoder also infers a per-agent context the decoder reads at every step (s22); 0: the paper's eq. 14
n_modes: 1  # > 1: K initial controls with mode probabilities, each rolled out: a Gaussian mixture (model study s18); 1: the paper
agent_frame: false  # true: encoder, dynamics, control and EKF in each agent's heading frame, rotation invariant by construction (model study s20)
infer_start_velocity: false  # true: the encoder also infers a correction of the last observed velocity the rollout starts from (model study s21)
