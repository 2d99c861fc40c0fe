"""The paper's model: control inference + control evolution + dynamics + EKF.

Encoder (graph + Mamba, eq. 9-13) infers the initial control ``u_0`` from the
observed history; the decoder evolves it (eq. 14); the dynamics (eq. 3 or
6-7) roll the state forward; the EKF time update (eq. 15-18) propagates the
covariance with the decoder's process noise.
"""
from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor, nn

from trajpred.contract import STATE_DIM, TrajectoryModel, check_current_state
from trajpred.errors import ConfigError
from trajpred.models.agent_frame import AgentFrame
from trajpred.models.arguments import require_non_negative, require_positive, require_positive_int
from trajpred.models.dense_gat import DenseBlocks
from trajpred.models.ekf import covariance_rollout, position_covariance
from trajpred.contract import Prediction


def layout_ptr(batch, x: Tensor) -> Tensor:
    """PyG's ``batch.ptr`` [S + 1], or ``[0, A]`` for a single ``Data``."""
    ptr = getattr(batch, "ptr", None)
    return ptr if ptr is not None else torch.tensor([0, x.shape[0]], device=x.device)


class ProposedModel(TrajectoryModel):
    r"""Graph-Mamba control encoder, control-evolution decoder, SSM/Koopman dynamics, EKF.

    Rollout for ``k = 0 .. pred_len-1``, from the last observed state
    ``s_0 = x[:, -1, :4]`` and ``P_0 = p0 I``:

    .. math::
        s_{k+1} = \psi(s_k, u_k), \quad
        P_{k+1} = F_k P_k F_k^T + Q(u_k), \quad
        u_{k+1} = A_3 u_k + B_3 g(s_k, u_k)

    with ``F_k = d psi / d s (s_k, u_k)``. The decoder's GNN uses the graph of
    the last observed step only; ground-truth future fields (``y``,
    ``fut_mask``) are never read.

    Args:
        encoder: factory (e.g. ``functools.partial(SingleMambaEncoder, hidden=64)``),
            called as ``encoder(in_features=node_features,
            static_features=static_features, out_features=control_dim + context_dim)``.
        decoder: factory, called as ``decoder(control_dim=control_dim,
            context_dim=context_dim)``.
        dynamics: factory, called as ``dynamics(control_dim=control_dim)``.
        pred_len: future steps ``T_pred``.
        dt: step length (s), e.g. 0.2 at 5 Hz.
        node_features: node features per observed step (9).
        static_features: static features per agent (8).
        control_dim: ``d_u``.
        p0: initial state covariance scale (``P_0 = p0 I``).
        relative_state: run the dynamics on each agent's state relative to its
            last observed position, ``s - (p_0, 0)``, and add ``p_0`` back to
            the predicted positions: what the dynamics learn cannot depend on
            where in the sample frame an agent is (with a free ``A``, a trained
            model's ``A`` read absolute positions). The decoder always sees the
            states in the common sample frame (its graph compares agents).
            ``False``: the paper's states in the sample frame.
        comoving: (needs ``relative_state``) run the dynamics in the frame
            that moves with each agent's last observed velocity ``v_0``: the
            state is ``(p_k - p_0 - v_0 k dt, v_k - v_0)``, its deviation from
            constant velocity. The double integrator is Galilean invariant,
            so without damping this is the same model as ``relative_state``;
            with the kinematic structure's damping, velocities relax towards
            ``v_0`` (constant velocity) instead of towards rest, and a
            control becomes a commanded velocity change whose position error
            grows linearly, not quadratically, with the horizon. The frame
            shift is deterministic, so the EKF covariance is unchanged.
            Required by the velocity-command dynamics
            (``dynamics.structure=velocity``).
        context_dim: width of a per-agent context ``c`` that the encoder
            infers beside ``u_0`` (its head outputs ``[u_0 || c]``) and the
            decoder reads at every step, ``u_{k+1} = A_3 u_k + B_3 g(s_k, u_k, c)``:
            the rollout's memory of the history is then not only the control,
            which also drives the dynamics and is contracted by a stable
            ``A_3``. 0: the paper's eq. 14.
        n_modes: ``K``. Above 1, the encoder infers ``K`` initial controls
            ``u_0^{(k)}`` and ``K`` mode logits (its head outputs
            ``[u_0^{(1)} .. u_0^{(K)} || logits || c]``); each control is
            evolved and rolled out with its own EKF, so the prediction is a
            Gaussian mixture with weights fixed over the horizon (MTP-GO's
            form, trained with its winner-takes-all warm-up and mixture NLL by
            :func:`~trajpred.models.losses.prediction_loss`). The modes are
            folded into the batch, so in the decoder's graph an agent's mode
            ``k`` meets its neighbours' mode ``k``. An extension beyond the
            paper's single Gaussian (model study s18); 1: the paper.
        agent_frame: (needs ``relative_state``, and an encoder that reads each
            agent's own relative history only: ``encoder.relative=true``,
            ``encoder.neighbours=false``) run everything in each agent's
            heading frame (:class:`~trajpred.models.agent_frame.AgentFrame`:
            origin at its last observed position, x axis along its last
            observed heading): the encoder reads the history turned into it,
            the dynamics, control and EKF roll out in it, and the decoder's
            graph turns each edge's offsets into its target's frame. The
            prediction then turns with a turned scene whatever the weights
            (tested to 1e-4 m): every direction shares what is learned, with
            no rotation augmentation, and the damping and the process noise
            act along and across the agent's heading. Context features stay
            in the scene frame, so the invariance holds where they carry no
            direction: rounD/inD's polar angle around the scene centre and
            ``data.rotation_angle_input=true`` write a scene-frame angle into
            them, which the prediction may then follow. An extension beyond
            the paper (model study s20); ``False``: the sample frame.
        infer_start_velocity: the encoder also infers a correction ``dv``
            of the last observed velocity (its head outputs ``[... || dv ||
            c]``, ``dv`` in units of the decoder's ``vel_scale``, zero at
            init), and the rollout starts from ``(p_0, v_0 + dv)``: a learned
            filter of the measured start. The velocity of the sample contract
            is a finite difference of positions; for a pedestrian who stands
            it is measurement noise, which an Euler step extrapolates at the
            first step whatever the control. With ``agent_frame``, ``dv`` is
            in the agent's frame. An extension beyond the paper (model study
            s21); ``False``: the measured state.

    Shapes (A = batch.num_nodes, T = pred_len, K = n_modes):
        forward(batch) -> Prediction with ``mean`` [A, T, 2], ``cov`` [A, T, 2, 2]
        and extras ``u`` [A, T, d_u] (the control driving each step), ``Q``
        [A, T, 4, 4], ``state`` [A, T, 4], ``P`` [A, T, 4, 4]. With ``K > 1``
        also ``mode_mean`` [A, K, T, 2], ``mode_cov`` [A, K, T, 2, 2],
        ``mode_prob`` [A, K]; ``mean``, ``cov`` and the extras are then the
        most probable mode's.
    """

    def __init__(
        self,
        *,
        encoder: Callable[..., nn.Module],
        decoder: Callable[..., nn.Module],
        dynamics: Callable[..., nn.Module],
        pred_len: int,
        dt: float,
        node_features: int = 9,
        static_features: int = 8,
        control_dim: int = 16,
        p0: float = 1e-5,
        relative_state: bool = False,
        comoving: bool = False,
        context_dim: int = 0,
        n_modes: int = 1,
        agent_frame: bool = False,
        infer_start_velocity: bool = False,
    ) -> None:
        super().__init__()
        require_positive_int(pred_len=pred_len, control_dim=control_dim, n_modes=n_modes)
        require_positive(dt=dt, p0=p0)
        require_non_negative(context_dim=context_dim)
        self.context_dim = int(context_dim)  # the decoder checks it
        self.n_modes = int(n_modes)
        self.n_logits = self.n_modes if self.n_modes > 1 else 0  # one mode needs no probability
        first = self.n_modes * control_dim + self.n_logits
        self.start_slice = slice(first, first + 2) if infer_start_velocity else None  # the velocity correction
        self.encoder = encoder(in_features=node_features, static_features=static_features,
                               out_features=first + (2 if infer_start_velocity else 0) + self.context_dim)
        if self.n_modes > 1 and getattr(self.encoder, "zero_head", False):
            raise ConfigError(
                f"model.n_modes={self.n_modes} needs encoder.zero_head=false: with a zero head every mode starts "
                "from the same control and winner-takes-all training never separates them"
            )
        self.decoder = decoder(control_dim=control_dim, context_dim=self.context_dim)
        if self.start_slice is not None:
            head = getattr(self.encoder, "head", None)
            if not isinstance(head, nn.Linear):
                raise ConfigError("model.infer_start_velocity=true needs an encoder with a linear output head")
            with torch.no_grad():  # the correction starts at 0: the measured state, as without it
                head.weight[self.start_slice].zero_()
                head.bias[self.start_slice].zero_()
        self.dynamics = dynamics(control_dim=control_dim)
        self.pred_len = int(pred_len)
        self.dt = float(dt)
        self.control_dim = control_dim
        self.p0 = float(p0)
        self.relative_state = bool(relative_state)
        if comoving and not relative_state:
            raise ConfigError("model.comoving=true needs model.relative_state=true (the co-moving frame is relative)")
        self.comoving = bool(comoving)
        if getattr(self.dynamics, "turns", False) and self.comoving:
            raise ConfigError(
                "dynamics.max_turn_rate needs model.comoving=false (the turn rotates the agent's velocity; in the "
                "co-moving frame the state holds only its deviation from the last observed one)"
            )
        self.agent_frame = bool(agent_frame)
        graph = getattr(self.encoder, "graph", None)  # the Mamba encoders' graph encoder
        if self.agent_frame and not (relative_state and graph is not None and graph.relative
                                     and not graph.neighbours):
            raise ConfigError(
                "model.agent_frame=true needs model.relative_state=true, encoder.relative=true and "
                "encoder.neighbours=false (an agent reads its own history only, in its own frame; the decoder's "
                "graph turns neighbours into it)"
            )
        if getattr(self.dynamics, "velocity_command", False) and not self.comoving:
            raise ConfigError(
                "dynamics.structure=velocity needs model.comoving=true (the control commands the deviation from the "
                "last observed velocity; in a fixed frame it would have to carry the velocity itself)"
            )

    def forward(self, batch) -> Prediction:
        """Predict all nodes of a PyG ``Batch``/``Data`` following the sample contract."""
        x, obs_mask = batch.x, batch.obs_mask
        check_current_state(obs_mask)
        ptr = layout_ptr(batch, x)
        layout = DenseBlocks.from_ptr(ptr)
        frame = AgentFrame.from_history(x) if self.agent_frame else None
        inferred = self.encoder(
            x=x if frame is None else frame.history_to_agent(x, obs_mask),
            obs_mask=obs_mask,
            static=batch.static,
            edge_index=batch.edge_index,
            edge_time=batch.edge_time,
            edge_attr=batch.edge_attr,
            blocks=layout,  # the encoder checks its per-step graphs are complete
        )
        n_agents, k_modes, d_u = x.shape[0], self.n_modes, self.control_dim
        u = inferred[:, : k_modes * d_u]
        logits = inferred[:, k_modes * d_u : k_modes * d_u + self.n_logits]
        context = inferred[:, inferred.shape[1] - self.context_dim :] if self.context_dim else None
        dv = None if self.start_slice is None else inferred[:, self.start_slice] * self.decoder.vel_scale
        s_ref = x[:, -1, :4]
        last_edges = batch.edge_index[:, batch.edge_time == x.shape[1] - 1]
        if k_modes > 1:
            # Modes folded into the batch, mode-major (row k A + a): each mode is a copy of the scene.
            u = u.view(n_agents, k_modes, d_u).transpose(0, 1).reshape(k_modes * n_agents, d_u)
            s_ref = s_ref.repeat(k_modes, 1)
            frame = None if frame is None else frame.repeat(k_modes)
            dv = None if dv is None else dv.repeat(k_modes, 1)
            context = None if context is None else context.repeat(k_modes, 1)
            shift = n_agents * torch.arange(k_modes, device=x.device)
            last_edges = (last_edges[:, None, :] + shift[None, :, None]).flatten(1)
            layout = DenseBlocks.from_ptr(torch.cat([(ptr[:-1][None] + shift[:, None]).flatten(),
                                                     ptr.new_tensor([k_modes * n_agents])]))
        blocks = layout if layout.pays_off(last_edges.shape[1]) else None  # else the decoder uses the edge list
        state, u_all, Q_all, P_all = self._rollout(s_ref, u, context, last_edges, blocks, frame, dv)
        extras = {"u": u_all, "Q": Q_all, "state": state, "P": P_all}
        if k_modes == 1:
            return Prediction(mean=state[..., :2], cov=position_covariance(P_all), extras=extras)
        modes = {name: v.view(k_modes, n_agents, *v.shape[1:]).transpose(0, 1) for name, v in extras.items()}
        pred = Prediction.from_modes(mode_mean=modes["state"][..., :2], mode_prob=torch.softmax(logits, dim=-1),
                                     mode_cov=position_covariance(modes["P"]))
        pred.extras = {name: pred.most_probable(v) for name, v in modes.items()}
        return pred

    def _rollout(self, s_ref: Tensor, u: Tensor, context: Tensor | None, last_edges: Tensor,
                 blocks: DenseBlocks | None, frame: AgentFrame | None = None, dv: Tensor | None = None,
                 ) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Roll the dynamics, the control evolution and the EKF out from ``s_ref`` [A, 4] and ``u_0`` [A, d_u],
        in each agent's ``frame`` where one is given, from the velocity corrected by ``dv`` [A, 2] (in that
        frame) where one is given.

        Returns the sample-frame states [A, T, 4], the controls driving each step [A, T, d_u], the process
        noise [A, T, 4, 4] and the state covariances [A, T, 4, 4] (both in the sample frame).
        """
        if frame is None:
            start, to_sample, rotation = s_ref, (lambda s: s), None
        else:  # the agent-frame state relative to the frame's origin: (0, R^T v_0)
            start = torch.cat([torch.zeros_like(s_ref[:, :2]), frame.vectors_to_agent(s_ref[:, 2:])], dim=-1)
            to_sample, rotation = frame.states_to_sample, frame.rotation()
        if dv is not None:
            start = torch.cat([start[:, :2], start[:, 2:] + dv], dim=-1)
        offset = self._frame_offset(start)
        s = start - offset(0)
        a3 = self.decoder.transition()  # constant over the rollout (with `stable`, a spectral norm: one SVD, not T)
        states, controls, jacobians = [], [], []
        for k in range(self.pred_len):
            s_next, F = self.dynamics.step_and_jacobian(s, u, self.dt)
            states.append(s_next + offset(k + 1))
            controls.append(u)
            jacobians.append(F)
            if k + 1 < self.pred_len:  # the decoder's graph compares agents: it reads sample-frame states
                u = self.decoder(to_sample(s + offset(k)), u, s_ref=s_ref, edge_index=last_edges, blocks=blocks,
                                 a3=a3, context=context, frame=rotation)
            s = s_next
        # The covariance never feeds back into the mean: its recursion runs after the mean's, the process
        # noise of all steps in one batch.
        u_all = torch.stack(controls, dim=1)  # [A, T, d_u]
        Q_all = self.decoder.process_noise(u_all.flatten(0, 1)).view(*u_all.shape[:2], STATE_DIM, STATE_DIM)
        P_all = covariance_rollout(torch.stack(jacobians, dim=1), Q_all, p0=self.p0)
        state = torch.stack(states, dim=1)
        if frame is not None:
            state, Q_all, P_all = (to_sample(state), frame.covariances_to_sample(Q_all),
                                   frame.covariances_to_sample(P_all))
        return state, u_all, Q_all, P_all

    def _frame_offset(self, s_ref: Tensor) -> Callable[[int], Tensor]:
        """``k -> `` the sample-frame state of the dynamics' origin at step ``k`` [A, 4] (zero unless relative)."""
        zero = torch.zeros_like(s_ref)
        if not self.relative_state:
            return lambda k: zero
        p0, v0 = s_ref[:, :2], s_ref[:, 2:]
        if not self.comoving:
            fixed = torch.cat([p0, torch.zeros_like(v0)], dim=-1)
            return lambda k: fixed
        return lambda k: torch.cat([p0 + (k * self.dt) * v0, v0], dim=-1)

    def interpretability(self) -> dict[str, Tensor]:
        """Learned constant matrices, detached: ``A``, ``B`` (ssm) or ``A1``, ``B1``, ``C``
        (koopman) of the dynamics, and ``A3``, ``B3`` of the control evolution."""
        mats = {**self.dynamics.matrices(), **self.decoder.matrices()}
        return {k: v.detach().clone() for k, v in mats.items()}
