# Linear state-space dynamics s' = A s + B u (eq. 3), Euler step; analytic EKF Jacobian.
_target_: trajpred.models.dynamics.LinearSSMDynamics
_partial_: true
structure: kinematic  # A = [[0, I], [0, -D]], damping learned, stable step; free: the paper's free A; velocity: the control sets the velocity (needs model.comoving)
integrator: euler  # heun | rk4 (EKF Jacobian of the same step)
damping_init: null  # kinematic damping at init (1/s); null: softplus(-6) = 0.0025, about none
max_turn_rate: null  # rad/s: the control also turns the velocity (constant control = constant turn rate; kinematic + euler); null: off
