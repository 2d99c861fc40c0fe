"""Agent dynamics: one step of the state ``s = (px, py, vx, vy)`` under control ``u``.

Euler (the paper's), Heun or RK4 (``integrator``); the formulas below are the Euler ones.

* :class:`LinearSSMDynamics` (paper eq. 3, "ssm"):
  ``s_{t+1} = s_t + (A s_t + B u_t) dt``; Jacobian ``I + A dt``.
* :class:`KoopmanDynamics` (paper eq. 6-7, "koopman"):
  ``s_{t+1} = s_t + (C A1 phi(s_t) + C B1 u_t) dt``, ``phi(s) = [s || MLP(s)]``,
  ``C = [I_4 0]``; Jacobian by ``torch.func.jacrev`` + ``vmap``.

Both initialise the free response to the double integrator ``A = [[0, I], [0,
0]]`` (positions integrate velocities) and ``B`` so that the control drives
mostly the acceleration rows: with ``u = 0`` the prediction starts as constant
velocity, the classic strong baseline.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.func import jacrev, vmap

from trajpred.contract import STATE_DIM
from trajpred.errors import ConfigError
from trajpred.models.softplus import inv_softplus



class Dynamics(nn.Module, ABC):
    """The dynamics contract the proposed model rolls out: one step and its state Jacobian."""

    @abstractmethod
    def step_and_jacobian(self, s: Tensor, u: Tensor, dt: float) -> tuple[Tensor, Tensor]:
        """``s_{t+1}`` [A, 4] and ``F = d s_{t+1} / d s_t`` [A, 4, 4] (the EKF's), from ``s`` [A, 4], ``u`` [A, d_u]."""

    @abstractmethod
    def matrices(self) -> dict[str, Tensor]:
        """The learned constant matrices, by their names in the paper (interpretability export)."""


#: Explicit one-step integrators of ds/dt = f(s, u), u held over the step.
INTEGRATORS = ("euler", "heun", "rk4")


def integrate(f, s: Tensor, u: Tensor, dt: float, method: str) -> Tensor:
    """One step of ``ds/dt = f(s, u)`` by forward Euler, Heun's method or classic RK4.

    Westny et al. ("Evaluation of Differentially Constrained Motion Models for
    Graph-Based Trajectory Prediction", IV 2023) found Euler clearly worse than
    Heun's method for MTP-GO-style models.
    """
    k1 = f(s, u)
    if method == "euler":
        return s + dt * k1
    if method == "heun":
        return s + 0.5 * dt * (k1 + f(s + dt * k1, u))
    k2 = f(s + 0.5 * dt * k1, u)
    k3 = f(s + 0.5 * dt * k2, u)
    k4 = f(s + dt * k3, u)
    return s + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def _check_integrator(method: str) -> str:
    if method not in INTEGRATORS:
        raise ConfigError(f"dynamics.integrator={method!r}: expected one of {', '.join(INTEGRATORS)}")
    return method


def double_integrator() -> Tensor:
    """``[[0, I], [0, 0]]`` [4, 4]: d/dt (p, v) = (v, 0)."""
    a = torch.zeros(STATE_DIM, STATE_DIM)
    a[0, 2] = a[1, 3] = 1.0
    return a


def _control_matrix_init(rows: int, control_dim: int, b_init_scale: float) -> Tensor:
    """Random ``B`` [rows, d_u]: acceleration rows (2, 3) at ``b_init_scale/sqrt(d_u)``,
    position rows 10x smaller, any further (lifted) rows 0."""
    b = torch.zeros(rows, control_dim)
    std = b_init_scale / math.sqrt(control_dim)
    b[2:4] = torch.randn(2, control_dim) * std
    b[0:2] = torch.randn(2, control_dim) * (0.1 * std)
    return b


class LinearSSMDynamics(Dynamics):
    r"""Linear state-space dynamics, Euler-discretised (paper eq. 3).

    .. math::
        s_{t+1} = s_t + (A s_t + B u_t)\,\Delta t, \qquad F_t = I + A\,\Delta t

    Args:
        control_dim: ``d_u``.
        b_init_scale: scale of ``B``'s random init (acceleration rows; position
            rows 10x smaller).
        structure: ``"free"``: all 16 entries of ``A`` learned (the paper's
            eq. 3). ``"kinematic"``: positions integrate velocities exactly and
            velocities decay with a learned damping, ``A = [[0, I], [0, -D]]``,
            ``D = diag(d)``, ``d >= 0`` (softplus, starting at ~0, i.e. the
            double integrator); ``d dt`` is capped at 2, so every eigenvalue
            of the discrete step ``I + A dt`` (1, 1, 1 - d dt) lies in
            [-1, 1] whatever the weights, and ``A`` never reads positions.
        damping_init: initial damping ``d`` (1/s) of the kinematic structure;
            ``None``: ``softplus(-6) = 0.0025``, about none (the double
            integrator). In the model's co-moving frame (``ProposedModel(
            comoving=True)``) the damping relaxes the velocity towards the
            last observed one rather than towards rest: with ``B u`` as a
            commanded velocity change, ``dv/dt = B u - d v`` is the first-order
            velocity lag of the social-force model (relaxation time ``1/d``,
            about 0.5 s for pedestrians, Helbing & Molnar 1995).
            ``"velocity"``: the control commands the next velocity, a
            discrete-time linear system with no continuous-time ``A``:
            ``v_{t+1} = B_v u_t``, ``p_{t+1} = p_t + v_{t+1} dt`` (step matrix
            ``diag(1, 1, 0, 0)``, ``B_v`` [2, d_u]). In the model's co-moving
            frame (``ProposedModel(comoving=True)``, required) ``v`` is the
            deviation from the last observed velocity, so the control is
            what Seq2Seq's decoder outputs each step, ``v_k = v_0 + head(h_k)``:
            a biased control costs position error linearly in the horizon
            and moves the position at the first step already (under the
            acceleration structures, step 1 is constant velocity whatever
            the control). Euler only.
        integrator: ``"euler"`` (the paper), ``"heun"`` or ``"rk4"``, the
            control held over the step. The EKF Jacobian is the exact one of
            the chosen step: ``I + hA``, ``+ (hA)^2/2`` (Heun), ``+ (hA)^3/6 +
            (hA)^4/24`` (RK4), the Taylor polynomial of ``exp(hA)``; with the
            kinematic structure the stability cap on ``d dt`` holds for Euler.
        max_turn_rate: (kinematic structure, Euler) also let the control turn
            the velocity: a learned readout gives each agent a turn rate
            ``omega_t = w_max tanh(w . u_t / w_max)`` (rad/s, at most
            ``max_turn_rate``), and the damped velocity is rotated by
            ``theta_t = omega_t dt``:
            ``v_{t+1} = R(theta_t) (I - dt D) v_t + dt B_v u_t``,
            ``p_{t+1} = p_t + dt (v_t + B_p u_t)``.
            Under the plain double integrator a sustained turn (a roundabout,
            a curving walker) needs an acceleration that rotates with the
            velocity, i.e. a control that keeps changing; here a constant
            control is a constant turn rate, the unicycle model's turn term
            added to the integrator, not replacing it (Westny et al., 2023,
            found low-order integrators more accurate than the unicycle and
            bicycle models for MTP-GO). A rotation keeps the speed, so every
            eigenvalue of the velocity block, ``(1 - d dt) e^{+-i theta}``,
            stays in the unit disc; the EKF Jacobian is
            ``[[I, dt I], [0, R(theta)(I - dt D)]]`` per agent. ``w`` starts
            at 0, so the model starts as the kinematic one. ``None``: off.
            Needs the velocity in a fixed frame (not ``model.comoving``).

    Shapes:
        s: [A, 4]; u: [A, d_u]; returns s_next [A, 4], jacobian [A, 4, 4].
    """

    STRUCTURES = ("free", "kinematic", "velocity")

    def __init__(self, *, control_dim: int, b_init_scale: float = 0.5, structure: str = "free",
                 integrator: str = "euler", damping_init: float | None = None,
                 max_turn_rate: float | None = None) -> None:
        super().__init__()
        self.integrator = _check_integrator(integrator)
        if structure not in self.STRUCTURES:
            raise ConfigError(f"dynamics.structure={structure!r}: expected one of {', '.join(self.STRUCTURES)}")
        self.max_turn_rate = None if max_turn_rate is None else float(max_turn_rate)
        if max_turn_rate is not None:
            if structure != "kinematic" or integrator != "euler" or not max_turn_rate > 0:
                raise ConfigError(
                    f"dynamics.max_turn_rate={max_turn_rate!r}: expected a turn rate > 0 (rad/s), with "
                    f"dynamics.structure=kinematic and dynamics.integrator=euler (got {structure!r}, {integrator!r})"
                )
            self.turn = nn.Parameter(torch.zeros(control_dim))
        self.control_dim = control_dim
        self.structure = structure
        if damping_init is not None and (structure != "kinematic" or not damping_init > 0):
            raise ConfigError(
                f"dynamics.damping_init={damping_init!r}: expected a damping > 0 (1/s), with dynamics.structure=kinematic"
            )
        if structure == "velocity":
            if integrator != "euler":
                raise ConfigError(
                    f"dynamics.integrator={integrator!r} with dynamics.structure=velocity: a velocity command is a "
                    "discrete step (no ODE to integrate); expected integrator=euler"
                )
            self.B = nn.Parameter(_control_matrix_init(STATE_DIM, control_dim, b_init_scale)[2:])
            return
        if structure == "free":
            self.A = nn.Parameter(double_integrator())
        else:
            raw = -6.0 if damping_init is None else float(inv_softplus(torch.tensor(float(damping_init))))
            self.raw_damping = nn.Parameter(torch.full((2,), raw))
        self.B = nn.Parameter(_control_matrix_init(STATE_DIM, control_dim, b_init_scale))

    @property
    def turns(self) -> bool:
        """Whether the control also turns the velocity (``max_turn_rate``); needs a fixed-frame velocity."""
        return self.max_turn_rate is not None

    def turn_angle(self, u: Tensor, dt: float) -> Tensor:
        """``theta = dt w_max tanh(w . u / w_max)`` [A] (rad) of :attr:`turns`."""
        w_max = self.max_turn_rate
        return dt * w_max * torch.tanh(u @ self.turn / w_max)

    def _turning_step_and_jacobian(self, s: Tensor, u: Tensor, dt: float) -> tuple[Tensor, Tensor]:
        theta = self.turn_angle(u, dt)
        cos, sin = torch.cos(theta)[:, None], torch.sin(theta)[:, None]
        keep = 1.0 - dt * self.capped_damping(dt)  # [2]: the damped share of each velocity
        bu = u @ self.B.T
        damped = s[:, 2:] * keep
        v_next = torch.cat([cos * damped[:, :1] - sin * damped[:, 1:],
                            sin * damped[:, :1] + cos * damped[:, 1:]], dim=-1) + dt * bu[:, 2:]
        s_next = torch.cat([s[:, :2] + dt * (s[:, 2:] + bu[:, :2]), v_next], dim=-1)
        eye2 = torch.eye(2, dtype=s.dtype, device=s.device).expand(s.shape[0], 2, 2)
        rot = torch.cat([cos, -sin, sin, cos], dim=-1).view(-1, 2, 2)
        jac = torch.cat([torch.cat([eye2, dt * eye2], dim=-1),
                         torch.cat([torch.zeros_like(eye2), rot * keep], dim=-1)], dim=-2)  # R(theta) diag(keep)
        return s_next, jac

    @property
    def velocity_command(self) -> bool:
        """Whether the control sets the velocity (``structure="velocity"``) rather than driving its derivative."""
        return self.structure == "velocity"

    @property
    def damping(self) -> Tensor:
        """Velocity damping ``d`` [2] (1/s) of the kinematic structure."""
        return F.softplus(self.raw_damping)

    def capped_damping(self, dt: float) -> Tensor:
        """The damping ``d`` [2] with ``d dt`` capped at 2: the Euler step's eigenvalue ``1 - d dt`` stays in [-1, 1]."""
        return torch.clamp(self.damping, max=2.0 / dt)

    def system_matrix(self, dt: float | None = None) -> Tensor:
        """``A`` [4, 4]; for the kinematic structure with ``d dt`` capped at 2 when ``dt`` is given."""
        if self.velocity_command:
            raise ConfigError("dynamics.structure=velocity is a discrete step: it has no continuous-time A")
        if self.structure == "free":
            return self.A
        d = self.damping if dt is None else self.capped_damping(dt)
        a = double_integrator().to(d)
        return a - torch.diag(torch.cat([d.new_zeros(2), d]))

    def step(self, s: Tensor, u: Tensor, dt: float) -> Tensor:
        """One step ``psi(s, u)`` of the chosen integrator."""
        if self.turns:
            return self._turning_step_and_jacobian(s, u, dt)[0]
        if self.velocity_command:
            v = u @ self.B.T
            return torch.cat([s[:, :2] + dt * v, v], dim=-1)
        a = self.system_matrix(dt)
        bu = u @ self.B.T
        return integrate(lambda x, _u: x @ a.T + bu, s, u, dt, self.integrator)

    def jacobian(self, s: Tensor, u: Tensor, dt: float) -> Tensor:
        """``d psi / d s`` (analytic: the integrator's polynomial in ``hA``), broadcast to [A, 4, 4]."""
        if self.turns:
            return self._turning_step_and_jacobian(s, u, dt)[1]
        eye = torch.eye(STATE_DIM, dtype=s.dtype, device=s.device)
        if self.velocity_command:  # the velocity is replaced, the position kept
            keep = torch.diag(torch.tensor([1.0, 1.0, 0.0, 0.0], dtype=s.dtype, device=s.device))
            return keep.expand(s.shape[0], STATE_DIM, STATE_DIM)
        ha = self.system_matrix(dt) * dt
        order = {"euler": 1, "heun": 2, "rk4": 4}[self.integrator]
        jac, term = eye, eye
        for k in range(1, order + 1):
            term = term @ ha / k
            jac = jac + term
        return jac.expand(s.shape[0], STATE_DIM, STATE_DIM)

    def step_and_jacobian(self, s: Tensor, u: Tensor, dt: float) -> tuple[Tensor, Tensor]:
        if self.turns:
            return self._turning_step_and_jacobian(s, u, dt)
        return self.step(s, u, dt), self.jacobian(s, u, dt)

    def matrices(self) -> dict[str, Tensor]:
        """Learned ``A`` [4, 4] and ``B`` [4, d_u] (and the turn readout ``w`` [d_u]), or the velocity
        command's ``Bv`` [2, d_u] (interpretability export)."""
        if self.velocity_command:
            return {"Bv": self.B}
        return {"A": self.system_matrix(), "B": self.B, **({"w_turn": self.turn} if self.turns else {})}


class KoopmanDynamics(Dynamics):
    r"""Deep Koopman dynamics with control, Euler-discretised (paper eq. 6-7).

    .. math::
        \varphi(s) = [s \,\|\, \mathrm{MLP}(s)], \qquad
        s_{t+1} = s_t + (C A_1 \varphi(s_t) + C B_1 u_t)\,\Delta t

    ``C`` keeps the first 4 coordinates, so only the first 4 rows of ``A1`` and
    ``B1`` drive the prediction; the lifted rows are kept (full square ``A1``
    as in eq. 6) for export and for an optional Koopman-consistency loss.
    ``A1[:4, :4]`` starts as the double integrator and the observables'
    coupling ``A1[:4, 4:]`` near 0, so the model starts as the linear SSM.

    Args:
        control_dim: ``d_u``.
        n_observables: learned observables (``phi`` has ``4 + n_observables``).
        hidden: MLP width.
        position_invariant: the MLP sees only the velocity. The sample frame's
            origin is arbitrary (highD: the target's first position), so
            observables of the absolute position would not generalise; set
            ``False`` for ``MLP(s)`` of the full (scaled) state.
        pos_scale, vel_scale: input divisors of the MLP (m, m/s).
        b_init_scale: as in :class:`LinearSSMDynamics`.
        coupling_init_std: std of ``A1[:4, 4:]``'s init.
        integrator: ``"euler"`` (the paper), ``"heun"`` or ``"rk4"``; the EKF
            Jacobian differentiates the whole step.

    Shapes:
        s: [A, 4]; u: [A, d_u]; returns s_next [A, 4], jacobian [A, 4, 4].
    """

    def __init__(
        self,
        *,
        control_dim: int,
        n_observables: int = 16,
        hidden: int = 32,
        position_invariant: bool = True,
        pos_scale: float = 50.0,
        vel_scale: float = 10.0,
        b_init_scale: float = 0.5,
        coupling_init_std: float = 0.01,
        integrator: str = "euler",
    ) -> None:
        super().__init__()
        self.integrator = _check_integrator(integrator)
        self.control_dim = control_dim
        self.n_observables = n_observables
        self.position_invariant = position_invariant
        self.register_buffer(
            "in_scale", torch.tensor([pos_scale, pos_scale, vel_scale, vel_scale]), persistent=False
        )
        d_in = 2 if position_invariant else STATE_DIM
        self.mlp = nn.Sequential(nn.Linear(d_in, hidden), nn.Tanh(), nn.Linear(hidden, n_observables))
        n_lift = STATE_DIM + n_observables
        a1 = torch.zeros(n_lift, n_lift)
        a1[:STATE_DIM, :STATE_DIM] = double_integrator()
        a1[:STATE_DIM, STATE_DIM:] = torch.randn(STATE_DIM, n_observables) * coupling_init_std
        self.A1 = nn.Parameter(a1)
        self.B1 = nn.Parameter(_control_matrix_init(n_lift, control_dim, b_init_scale))
        c = torch.zeros(STATE_DIM, n_lift)
        c[:, :STATE_DIM] = torch.eye(STATE_DIM)
        self.register_buffer("C", c, persistent=False)

    def observables(self, s: Tensor) -> Tensor:
        """``phi(s) = [s || MLP(s)]``. Shapes: s [..., 4] -> [..., 4 + n_observables]."""
        z = s / self.in_scale
        if self.position_invariant:
            z = z[..., 2:]
        return torch.cat([s, self.mlp(z)], dim=-1)

    def derivative(self, s: Tensor, u: Tensor) -> Tensor:
        """``ds/dt = C A1 phi(s) + C B1 u``. Works on [A, 4] and on single states [4]."""
        return self.observables(s) @ (self.C @ self.A1).T + u @ (self.C @ self.B1).T

    def step(self, s: Tensor, u: Tensor, dt: float) -> Tensor:
        """One step ``psi(s, u)`` of the chosen integrator. Works on [A, 4] and on single states [4]."""
        return integrate(self.derivative, s, u, dt, self.integrator)

    def step_and_jacobian(self, s: Tensor, u: Tensor, dt: float) -> tuple[Tensor, Tensor]:
        """``psi(s, u)`` and ``d psi / d s`` [A, 4, 4] in one reverse-mode pass per agent."""

        def f(s1: Tensor, u1: Tensor) -> tuple[Tensor, Tensor]:
            out = self.step(s1, u1, dt)
            return out, out

        jac, s_next = vmap(jacrev(f, argnums=0, has_aux=True))(s, u)
        return s_next, jac

    def jacobian(self, s: Tensor, u: Tensor, dt: float) -> Tensor:
        """``d psi / d s`` [A, 4, 4] by ``vmap(jacrev)`` (differentiable w.r.t. the parameters)."""
        return self.step_and_jacobian(s, u, dt)[1]

    def matrices(self) -> dict[str, Tensor]:
        """Learned ``A1``, ``B1`` and the fixed truncation ``C`` (for interpretability export)."""
        return {"A1": self.A1, "B1": self.B1, "C": self.C}
