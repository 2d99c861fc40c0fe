# Nonlinear deep Koopman dynamics s' = C A1 phi(s) + C B1 u, phi(s) = [s || MLP(s)] (eqs. 6-7).
_target_: trajpred.models.dynamics.KoopmanDynamics
_partial_: true
integrator: euler  # heun | rk4 (EKF Jacobian of the same step)
