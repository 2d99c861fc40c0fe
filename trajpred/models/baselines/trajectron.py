"""Trajectron++ baseline (Table 1, row "Trajectron++")."""
from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from trajpred.data.recording import AGENT_CLASSES
from trajpred.contract import TrajectoryModel, check_current_state
from trajpred.errors import ConfigError
from trajpred.distributions import gaussian_nll_2d
from trajpred.models.arguments import require_dropout, require_positive_int, require_positive, require_non_negative
from trajpred.models.baselines.trajectron_parts import (
    STATE_DIM,
    AdditiveAttention,
    categorical_kl,
    gaussian_cholesky_2d,
    mutual_information,
    sigmoid_anneal,
    single_integrator_step,
    unicycle_step,
)
from trajpred.models.ekf import covariance_rollout
from trajpred.models.graph_encoder import NodeFeatureScaler
from trajpred.contract import Prediction

#: Edge types: the neighbour's dynamics group (0 = unicycle, 1 = single integrator).
NUM_EDGE_TYPES = 2


class Trajectron(TrajectoryModel):
    r"""Trajectron++: graph-structured CVAE with a discrete latent and dynamics-integrated GMM output.

    From "Trajectron++: Dynamically-Feasible Trajectory Forecasting With
    Heterogeneous Data" (Salzmann, Ivanovic, Chakravarty, Pavone, ECCV 2020).

    * **Encoder** ``x``: an LSTM over the node's observed states (history
      encoding); per edge type, the states of the neighbours present at each
      step are summed and, joined with the node's own states, run through an
      LSTM (edge encodings); additive attention with the history encoding as
      query combines the edge encodings. ``x = [history, edge influence]``.
    * **Latent** ``z``: one categorical with ``K`` values (N = 1, K = 25).
      Prior ``p(z|x)``: MLP; posterior ``q(z|x,y)``: linear on ``x`` and a
      bi-directional LSTM over the ground-truth future (its forward initial
      state from the present state). ``y`` is read only in training mode.
      Logits are centred and clipped at ``c`` (annealed 0.05 -> 5).
    * **Decoder**: for every ``z`` value, a GRU (initial state linear in
      ``[z, x]``, input ``[z, x, a_{t-1}]``) emits a 2-D Gaussian over the
      control at each future step (GMM with 1 component per ``z``). Controls
      drive a unicycle (yaw rate, acceleration) for vehicles and a single
      integrator (velocity) for pedestrians; the position covariance is
      propagated through the linearised dynamics,
      ``P' = F_s P F_s^T + F_u Sigma_u F_u^T``.
    * **Loss** (training mode, :meth:`loss`):
      ``-(E_q[log p(y|x,z)] - beta KL(q||p) + alpha I(x;z))`` per valid point,
      with ``log p(y_t|x,z)`` clamped at 6 nats, the batch-mean KL floored at
      ``kl_min`` (free bits), ``beta`` sigmoid-annealed 0 -> 100 over the
      training steps and ``I`` the batch estimate of the prior's mutual
      information (Trajectron++'s ``mutual_inf_p``).

    Output: :meth:`Prediction.from_modes` over the ``K`` latent values with
    ``mode_prob = p(z|x)`` and the per-``z`` Gaussians, so the point metrics use
    the mean of the most likely ``z`` (Trajectron++'s "most likely" mode;
    the seed paper averages samples of the most probable component, whose
    expectation is this mean). In eval mode ``samples`` holds ``num_samples``
    draws of the full predictive (``z ~ p(z|x)``, then the linearised
    Gaussian trajectory of that ``z``), which the KDE NLL scores.

    Adapted to this data (and why):

    * One model for all classes (the original trains one per node type on
      nuScenes/ETH); the class one-hot and size enter every step's features.
      Edge types are the neighbour's dynamics group (2 LSTMs), not
      (node type, neighbour type) pairs.
    * Pedestrians (``single_integrator_classes``) use the single integrator,
      all other classes the unicycle. The single integrator's velocity is
      ``v_last + velocity_scale * mu`` and the unicycle starts with heading
      = the last velocity's direction (the recorded heading below
      ``min_heading_speed``), so a zero control output is constant velocity:
      well conditioned from the first step. The unicycle step uses the
      midpoint rule instead of the closed form (see
      :func:`~trajpred.models.baselines.trajectron_parts.unicycle_step`).
    * ``E_q`` is, as in Trajectron++ (``k = 1``), one Gumbel-softmax sample
      of q per agent (``train_latent="gumbel"``, the default), or exactly
      the q-weighted sum over the K decoded values (``"exact"``, lower
      variance, but K = 25 times the decoder cost: ~4 s instead of ~0.3 s
      per 64-sample step on one CPU thread).
    * The decoder feeds back the mean control (Trajectron++ feeds a sample),
      so that each ``z``'s predictive is exactly one Gaussian per step and
      ``samples`` share its moments.
    * Inputs are relative to the last observed position (own history,
      neighbours, future) and scaled by fixed divisors
      (:class:`~trajpred.models.graph_encoder.NodeFeatureScaler`); masked
      steps enter as zeros with a presence flag. No map, no robot node, no
      edge addition/removal filters (the samples' edges are presence edges).

    Args:
        pred_len: future steps ``T``.
        dt: step length (s).
        node_features: node features per observed step (9).
        static_features: static features per agent (8).
        history_hidden: node history LSTM (32, ``enc_rnn_dim_history``).
        edge_hidden: edge LSTM and attention width (32, ``enc_rnn_dim_edge``).
        future_hidden: future bi-LSTM per direction (32, ``enc_rnn_dim_future``).
        latent_hidden: hidden width of the ``p(z|x)`` MLP (32, ``p_z_x_MLP_dims``).
        dec_hidden: decoder GRU (128, ``dec_rnn_dim``).
        latent_values: ``K`` (25).
        num_samples: ``S`` draws in eval mode (0: none).
        train_latent: ``"exact"``: ``E_q`` as the q-weighted sum over all K
            decoded values (K times the decoder cost of one code);
            ``"gumbel"``: Trajectron++'s one relaxed (Gumbel-softmax) sample of
            q per agent (``k = 1``), temperature annealed ``tau_init`` ->
            ``tau_final`` by ``tau_decay_rate`` per step (2, 0.05, 0.997).
        kl_weight, kl_weight_start, kl_crossover, kl_sigmoid_divisor: KL weight
            ``beta`` annealed from start to ``kl_weight`` around step
            ``kl_crossover`` with width ``kl_crossover / kl_sigmoid_divisor``
            (100, 0, 400, 4).
        kl_min: floor of the batch-mean KL (0.07).
        info_weight: ``alpha`` (1).
        z_logit_clip_start, z_logit_clip_final, z_logit_clip_crossover,
            z_logit_clip_divisor: logit clip schedule (0.05, 5, 300, 5).
        log_lik_max: clamp of ``log p(y_t | x, z)`` (6).
        rnn_dropout: dropout on the LSTM encodings (0.25, keep 0.75).
        mlp_dropout: dropout in the ``p(z|x)`` MLP (0.1, keep 0.9).
        single_integrator_classes: class names (of ``AGENT_CLASSES``) with
            single-integrator dynamics.
        yaw_rate_scale, accel_scale, velocity_scale: output scale of the
            controls (rad/s, m/s^2, m/s).
        log_sigma_min, log_sigma_max: clamp of the controls' log std (-10, 10).
        max_corr: bound of the controls' correlation.
        p0: initial state covariance ``P_0 = p0 I`` (keeps ``P`` positive definite).
        min_heading_speed: speed (m/s) below which the unicycle starts from the
            recorded heading.
        feature_scale: per-feature divisors (default: the graph encoder's).

    Shapes (A = batch.num_nodes, T = pred_len, K = latent_values, S = num_samples):
        forward(batch) -> Prediction with ``mean`` [A, T, 2], ``cov`` [A, T, 2, 2].
        Eval mode: ``mode_mean`` [A, K, T, 2], ``mode_cov`` [A, K, T, 2, 2],
        ``mode_prob`` [A, K] and ``samples`` [A, S, T, 2]. Training mode:
        ``loss`` (0-dim), extras ``q`` [A, K] (the posterior) and the modes as
        in eval (``"exact"``) or, for ``"gumbel"``, ``mean``/``cov`` of the
        sampled code only.
    """

    def __init__(
        self,
        *,
        pred_len: int,
        dt: float,
        node_features: int = 9,
        static_features: int = 8,
        history_hidden: int = 32,
        edge_hidden: int = 32,
        future_hidden: int = 32,
        latent_hidden: int = 32,
        dec_hidden: int = 128,
        latent_values: int = 25,
        num_samples: int = 100,
        train_latent: str = "gumbel",
        tau_init: float = 2.0,
        tau_final: float = 0.05,
        tau_decay_rate: float = 0.997,
        kl_weight: float = 100.0,
        kl_weight_start: float = 0.0,
        kl_crossover: float = 400.0,
        kl_sigmoid_divisor: float = 4.0,
        kl_min: float = 0.07,
        info_weight: float = 1.0,
        z_logit_clip_start: float = 0.05,
        z_logit_clip_final: float = 5.0,
        z_logit_clip_crossover: float = 300.0,
        z_logit_clip_divisor: float = 5.0,
        log_lik_max: float = 6.0,
        rnn_dropout: float = 0.25,
        mlp_dropout: float = 0.1,
        single_integrator_classes: Sequence[str] = ("pedestrian",),
        yaw_rate_scale: float = 0.5,
        accel_scale: float = 3.0,
        velocity_scale: float = 2.0,
        log_sigma_min: float = -10.0,
        log_sigma_max: float = 10.0,
        max_corr: float = 0.99,
        p0: float = 1e-4,
        min_heading_speed: float = 0.5,
        feature_scale: Sequence[float] | None = None,
    ) -> None:
        super().__init__()
        require_positive_int(
            pred_len=pred_len,
            history_hidden=history_hidden,
            edge_hidden=edge_hidden,
            future_hidden=future_hidden,
            latent_hidden=latent_hidden,
            dec_hidden=dec_hidden,
            latent_values=latent_values,
        )
        require_positive(
            dt=dt,
            kl_crossover=kl_crossover,
            kl_sigmoid_divisor=kl_sigmoid_divisor,
            z_logit_clip_start=z_logit_clip_start,
            z_logit_clip_final=z_logit_clip_final,
            z_logit_clip_crossover=z_logit_clip_crossover,
            z_logit_clip_divisor=z_logit_clip_divisor,
            yaw_rate_scale=yaw_rate_scale,
            accel_scale=accel_scale,
            velocity_scale=velocity_scale,
            p0=p0,
        )
        require_non_negative(
            kl_weight=kl_weight,
            kl_weight_start=kl_weight_start,
            kl_min=kl_min,
            info_weight=info_weight,
            min_heading_speed=min_heading_speed,
        )
        if train_latent not in ("exact", "gumbel"):
            raise ConfigError(f"model.train_latent={train_latent!r}: expected 'exact' or 'gumbel'")
        if not 0 < tau_final <= tau_init or not 0 < tau_decay_rate <= 1:
            raise ConfigError(
                f"model.tau_init={tau_init}, tau_final={tau_final}, tau_decay_rate={tau_decay_rate}: "
                "expected 0 < tau_final <= tau_init and 0 < tau_decay_rate <= 1"
            )
        if num_samples < 0:
            raise ConfigError(f"model.num_samples={num_samples}: expected >= 0")
        require_dropout(rnn_dropout=rnn_dropout, mlp_dropout=mlp_dropout)
        if not log_sigma_min < log_sigma_max:
            raise ConfigError(f"model.log_sigma_min={log_sigma_min} must be < log_sigma_max={log_sigma_max}")
        if not 0 <= max_corr < 1:
            raise ConfigError(f"model.max_corr={max_corr}: expected [0, 1)")
        unknown = [c for c in single_integrator_classes if c not in AGENT_CLASSES]
        if unknown:
            raise ConfigError(f"model.single_integrator_classes: {unknown} not in {', '.join(AGENT_CLASSES)}")
        if static_features < len(AGENT_CLASSES):
            raise ConfigError(f"model.static_features={static_features}: the class one-hot needs {len(AGENT_CLASSES)}")

        self.pred_len, self.dt = int(pred_len), float(dt)
        self.K, self.num_samples = int(latent_values), int(num_samples)
        self.kl = dict(
            start=kl_weight_start, finish=kl_weight, center=kl_crossover, width=kl_crossover / kl_sigmoid_divisor
        )
        self.clip = dict(start=z_logit_clip_start, finish=z_logit_clip_final, center=z_logit_clip_crossover,
                         width=z_logit_clip_crossover / z_logit_clip_divisor)
        self.train_latent = train_latent
        self.tau_init, self.tau_final, self.tau_decay_rate = float(tau_init), float(tau_final), float(tau_decay_rate)
        self.kl_min, self.info_weight, self.log_lik_max = float(kl_min), float(info_weight), float(log_lik_max)
        self.log_sigma_min, self.log_sigma_max = float(log_sigma_min), float(log_sigma_max)
        self.max_corr, self.p0 = float(max_corr), float(p0)
        self.min_heading_speed, self.velocity_scale = float(min_heading_speed), float(velocity_scale)
        si = torch.tensor([c in single_integrator_classes for c in AGENT_CLASSES])
        self.register_buffer("si_class", si, persistent=False)
        self.register_buffer("unicycle_scale", torch.tensor([yaw_rate_scale, accel_scale]), persistent=False)
        # Optimiser steps seen (training-mode forwards): drives the KL and logit-clip annealing.
        self.register_buffer("train_steps", torch.zeros((), dtype=torch.long))

        self.scaler = NodeFeatureScaler(
            in_features=node_features, static_features=static_features, feature_scale=feature_scale
        )
        f = self.scaler.out_features + 1  # + presence flag
        self.history = nn.LSTM(f, history_hidden, batch_first=True)
        self.edges = nn.ModuleList(nn.LSTM(2 * f - 1, edge_hidden, batch_first=True) for _ in range(NUM_EDGE_TYPES))
        self.attention = AdditiveAttention(enc_dim=edge_hidden, query_dim=history_hidden)
        x_dim = history_hidden + edge_hidden
        self.rnn_dropout = nn.Dropout(rnn_dropout)
        # future: rel. position, velocity (scaled) + validity flag
        self.future = nn.LSTM(5, future_hidden, batch_first=True, bidirectional=True)
        self.future_h0 = nn.Linear(f - 1, future_hidden)
        self.future_c0 = nn.Linear(f - 1, future_hidden)
        self.p_z = nn.Sequential(
            nn.Linear(x_dim, latent_hidden), nn.ReLU(), nn.Dropout(mlp_dropout), nn.Linear(latent_hidden, self.K)
        )
        self.q_z = nn.Linear(x_dim + 2 * future_hidden, self.K)  # q_z_xy_MLP_dims = None in Trajectron++
        # GRU over [z, x, a_{t-1}] with the constant [z, x] part of the input projection precomputed;
        # Embedding(K, .) is the linear map of the one-hot z.
        h = dec_hidden
        self.dec_hidden = h
        self.dec_h0_x, self.dec_h0_z = nn.Linear(x_dim, h), nn.Embedding(self.K, h)
        self.dec_in_x, self.dec_in_z = nn.Linear(x_dim, 3 * h), nn.Embedding(self.K, 3 * h)
        self.dec_in_a = nn.Linear(2, 3 * h, bias=False)
        self.dec_hh = nn.Linear(h, 3 * h)
        self.state_action = nn.Linear(f - 1, 2)  # a_0 from the present state
        self.to_control = nn.Linear(h, 5)  # mu (2), log sigma (2), corr (1)
        for emb in (self.dec_h0_z, self.dec_in_z):
            nn.init.normal_(emb.weight, std=0.1)
        # start as constant velocity with moderate control noise
        nn.init.zeros_(self.to_control.weight)
        nn.init.zeros_(self.to_control.bias)

    # ------------------------------------------------------------------ schedules
    def kl_weight(self) -> float:
        return sigmoid_anneal(float(self.train_steps), **self.kl)

    def logit_clip(self) -> float:
        return sigmoid_anneal(float(self.train_steps), **self.clip)

    def temperature(self) -> float:
        """Gumbel-softmax temperature ``(tau_0 - tau_f) rate^step + tau_f`` (Trajectron++'s exp annealer)."""
        return (self.tau_init - self.tau_final) * self.tau_decay_rate ** float(self.train_steps) + self.tau_final

    def _log_probs(self, logits: Tensor) -> Tensor:
        logits = logits - logits.mean(-1, keepdim=True)
        if self.training:  # the clip keeps early training exploring; Trajectron++ clips in training only
            c = self.logit_clip()
            logits = logits.clamp(-c, c)
        return torch.log_softmax(logits, dim=-1)

    # ------------------------------------------------------------------ encoder
    def encode(self, batch) -> tuple[Tensor, Tensor]:
        """``x`` [A, history_hidden + edge_hidden] and the present-state features [A, F]."""
        x, m, static = batch.x, batch.obs_mask, batch.static
        n, t_obs, _ = x.shape
        p_last = x[:, -1, :2]
        rel = torch.cat([x[..., :2] - p_last[:, None], x[..., 2:]], dim=-1)
        rel = torch.where(m[..., None], rel, torch.zeros((), dtype=x.dtype, device=x.device))
        flag = m.to(x.dtype)[..., None]
        feats = self.scaler(rel, m, static)  # [A, T, F]
        own = torch.cat([feats, flag], dim=-1)
        hist = self.rnn_dropout(self.history(own)[0][:, -1])

        # Neighbour states relative to the receiving node's present position, summed per
        # (receiver, step, edge type): Trajectron++'s "sum" edge-state combination.
        src, dst = batch.edge_index
        te = batch.edge_time
        xn = x[src, te]
        xn = torch.cat([xn[:, :2] - p_last[dst], xn[:, 2:]], dim=-1)
        fn = self.scaler(xn[:, None], torch.ones(xn.shape[0], 1, dtype=torch.bool, device=x.device), static[src])[:, 0]
        etype = self.dynamics_group(static)[src]
        idx = (dst * t_obs + te) * NUM_EDGE_TYPES + etype
        summed = feats.new_zeros(n * t_obs * NUM_EDGE_TYPES, fn.shape[-1]).index_add_(0, idx, fn)
        summed = summed.view(n, t_obs, NUM_EDGE_TYPES, -1)
        enc = [
            self.rnn_dropout(lstm(torch.cat([summed[:, :, c], own], dim=-1))[0][:, -1])
            for c, lstm in enumerate(self.edges)
        ]
        influence, _ = self.attention(torch.stack(enc, dim=1), hist)
        return torch.cat([hist, influence], dim=-1), feats[:, -1]

    def dynamics_group(self, static: Tensor) -> Tensor:
        """1 for single-integrator agents, 0 for unicycle agents. [A] long."""
        onehot = static[:, : len(AGENT_CLASSES)]
        return ((onehot > 0.5) & self.si_class).any(-1).long()

    def encode_future(self, batch, present: Tensor) -> Tensor:
        """Bi-LSTM over the ground-truth future (training only). [A, 2 * future_hidden]."""
        y, fm = batch.y, batch.fut_mask
        p_last = batch.x[:, -1, :2]
        scale = self.scaler.scale
        yf = torch.cat([(y[..., :2] - p_last[:, None]) / scale[:2], y[..., 2:4] / scale[2:4]], dim=-1)
        yf = torch.where(fm[..., None], yf, torch.zeros((), dtype=yf.dtype, device=yf.device))
        yf = torch.cat([yf, fm.to(yf.dtype)[..., None]], dim=-1)
        h0 = torch.stack([self.future_h0(present), torch.zeros_like(self.future_h0(present))])
        c0 = torch.stack([self.future_c0(present), torch.zeros_like(self.future_c0(present))])
        _, (h_n, _) = self.future(yf, (h0, c0))
        return self.rnn_dropout(torch.cat([h_n[0], h_n[1]], dim=-1))

    # ------------------------------------------------------------------ decoder
    def _initial_state(self, batch, si: Tensor) -> Tensor:
        """(0, 0, heading, speed) for the unicycle, (0, 0, vx, vy) for the single integrator. [A, 4]"""
        last = batch.x[:, -1]
        v = last[:, 2:4]
        speed = v.norm(dim=-1)
        heading = torch.where(speed > self.min_heading_speed, torch.atan2(v[:, 1], v[:, 0]), last[:, 6])
        zero = torch.zeros_like(speed)
        uni = torch.stack([zero, zero, heading, speed], dim=-1)
        single = torch.stack([zero, zero, v[:, 0], v[:, 1]], dim=-1)
        return torch.where(si[:, None], single, uni)

    def decode(self, x_enc: Tensor, present: Tensor, batch, z: Tensor, log_p: Tensor | None = None, n_draws: int = 0):
        """Roll out ``M`` latent codes per agent.

        ``z`` [A, M, K] holds one-hot codes (all ``K`` values: ``M = K``, the
        identity) or relaxed one-hot samples (``M = 1``); the decoder is linear
        in ``z``, so both go through the same weights.

        Returns position means [A, M, T, 2] and covariances [A, M, T, 2, 2]
        relative to the last observed position, and (``n_draws > 0``, with
        ``log_p`` and ``M = K``) draws [A, n_draws, T, 2] with ``z ~ p(z|x)``
        and the linearised Gaussian trajectory of that ``z``:
        ``d' = F_s d + F_u L_u eps``, ``d_0 ~ N(0, p0 I)``, whose marginals are
        exactly the returned covariances.
        """
        a_n, k, h_dim = x_enc.shape[0], z.shape[1], self.dec_hidden
        rows = a_n * k
        si = self.dynamics_group(batch.static).bool()
        si_rows = si.repeat_interleave(k)
        gi_const = (self.dec_in_x(x_enc)[:, None] + z @ self.dec_in_z.weight).reshape(rows, 3 * h_dim)
        h = (self.dec_h0_x(x_enc)[:, None] + z @ self.dec_h0_z.weight).reshape(rows, h_dim)
        a = self.state_action(present).repeat_interleave(k, dim=0)
        v_last = batch.x[:, -1, 2:4]
        scale = torch.where(
            si[:, None], torch.full_like(v_last, self.velocity_scale), self.unicycle_scale.to(v_last.dtype)
        )
        offset = torch.where(si[:, None], v_last, torch.zeros_like(v_last))
        scale, offset = scale.repeat_interleave(k, dim=0), offset.repeat_interleave(k, dim=0)
        s = self._initial_state(batch, si).repeat_interleave(k, dim=0)
        if n_draws:
            z_draw = torch.multinomial(log_p.exp(), n_draws, replacement=True)  # [A, S]
            pick = (torch.arange(a_n, device=x_enc.device)[:, None] * k + z_draw).reshape(-1)
            d = self.p0**0.5 * torch.randn(pick.numel(), STATE_DIM, 1, dtype=x_enc.dtype, device=x_enc.device)
        means, jacobians, noises, draws = [], [], [], []
        for _ in range(self.pred_len):
            gi = torch.addmm(gi_const, a, self.dec_in_a.weight.T)
            gh = self.dec_hh(h)
            i_r, i_z, i_n = gi.chunk(3, dim=-1)
            h_r, h_z, h_n = gh.chunk(3, dim=-1)
            r = torch.sigmoid(i_r + h_r)
            zg = torch.sigmoid(i_z + h_z)
            h = (1 - zg) * torch.tanh(i_n + r * h_n) + zg * h
            out = self.to_control(h)
            mu = out[:, :2]
            sigma = scale * out[:, 2:4].clamp(self.log_sigma_min, self.log_sigma_max).exp()
            corr = self.max_corr * torch.tanh(out[:, 4])
            u = offset + scale * mu
            s_u, fs_u, fu_u = unicycle_step(s, u, self.dt)
            s_i, fs_i, fu_i = single_integrator_step(s, u, self.dt)
            s = torch.where(si_rows[:, None], s_i, s_u)
            f_s = torch.where(si_rows[:, None, None], fs_i, fs_u)
            g = torch.where(si_rows[:, None, None], fu_i, fu_u) @ gaussian_cholesky_2d(sigma, corr)
            means.append(s[:, :2])
            jacobians.append(f_s)
            noises.append(g @ g.transpose(-1, -2))
            if n_draws:
                eps = torch.randn(pick.numel(), 2, 1, dtype=x_enc.dtype, device=x_enc.device)
                d = f_s[pick] @ d + g[pick] @ eps
                draws.append(s[pick, :2] + d[:, :2, 0])
            a = mu  # Trajectron++ feeds back the control (a sample there; the mean here, see class doc)
        mean = torch.stack(means, dim=1).view(a_n, k, self.pred_len, 2)
        # the covariance never feeds back into the mean or the draws: its recursion runs after them, all steps at once
        P_all = covariance_rollout(torch.stack(jacobians, dim=1), torch.stack(noises, dim=1), p0=self.p0)
        cov = P_all[..., :2, :2].reshape(a_n, k, self.pred_len, 2, 2)
        samples = torch.stack(draws, dim=1).view(a_n, n_draws, self.pred_len, 2) if n_draws else None
        return mean, cov, samples

    # ------------------------------------------------------------------ objective
    def elbo_loss(self, batch, mean: Tensor, cov: Tensor, weight: Tensor, log_p: Tensor, log_q: Tensor) -> Tensor:
        """Negative ELBO plus information term, per valid future point (see class doc).

        ``mean`` [A, M, T, 2], ``cov`` [A, M, T, 2, 2]: the decoded codes;
        ``weight`` [A, M]: their weights in ``E_q`` (q itself for the exact sum
        over all K values, 1 for one posterior sample).
        """
        fm = batch.fut_mask.bool()
        valid = fm.any(1)
        if not bool(valid.any()):
            return log_p.sum() * 0.0 + mean.sum() * 0.0
        y = torch.where(fm[..., None], batch.y[..., :2] - batch.x[:, -1, None, :2], torch.zeros((), dtype=mean.dtype))
        log_lik = -gaussian_nll_2d(y[:, None] - mean, cov).clamp(min=-self.log_lik_max)  # log p <= log_lik_max
        log_lik = torch.where(fm[:, None], log_lik, torch.zeros((), dtype=mean.dtype)).sum(-1)  # [A, K]
        expected = (weight * log_lik).sum(-1)[valid]
        kl = categorical_kl(log_q[valid], log_p[valid]).mean().clamp(min=self.kl_min)
        info = mutual_information(log_p[valid])
        steps_per_agent = fm.sum() / valid.sum()
        elbo = expected.mean() - self.kl_weight() * kl + self.info_weight * info
        return -elbo / steps_per_agent

    def loss(self, pred: Prediction, batch) -> Tensor | None:
        """The negative ELBO (:meth:`elbo_loss`) of a training-mode prediction; ``None`` in eval mode
        (no posterior: the house objective, the mixture NLL, scores validation)."""
        e = pred.extras or {}
        if "log_q" not in e:
            return None
        return self.elbo_loss(batch, e["elbo_mean"], e["elbo_cov"], e["elbo_weight"], e["log_p"], e["log_q"])

    def forward(self, batch) -> Prediction:
        """Predict all nodes of a PyG ``Batch``/``Data`` following the sample contract."""
        check_current_state(batch.obs_mask)
        x_enc, present = self.encode(batch)
        log_p = self._log_probs(self.p_z(x_enc))
        p_last = batch.x[:, -1, :2][:, None, None]
        one_hot = torch.eye(self.K, dtype=x_enc.dtype, device=x_enc.device).expand(x_enc.shape[0], -1, -1)
        if not self.training:
            mean, cov, samples = self.decode(x_enc, present, batch, one_hot, log_p, self.num_samples)
            pred = Prediction.from_modes(mean + p_last, log_p.exp(), cov)
            pred.samples = None if samples is None else samples + p_last
            return pred
        log_q = self._log_probs(self.q_z(torch.cat([x_enc, self.encode_future(batch, present)], dim=-1)))
        if self.train_latent == "exact":
            mean, cov, _ = self.decode(x_enc, present, batch, one_hot)
            weight = log_q.exp()
            pred = Prediction.from_modes(mean + p_last, log_p.exp(), cov)
        else:  # Trajectron++: one Gumbel-softmax sample of q per agent
            tau = self.temperature()
            tau = torch.tensor(tau, dtype=x_enc.dtype, device=x_enc.device)
            z = torch.distributions.RelaxedOneHotCategorical(tau, logits=log_q).rsample()
            mean, cov, _ = self.decode(x_enc, present, batch, z[:, None])
            weight = torch.ones_like(log_q[:, :1])
            pred = Prediction(mean=mean[:, 0] + p_last[:, 0], cov=cov[:, 0])
        # What the ELBO needs beyond the prediction (see loss); never scored.
        pred.extras = {"q": log_q.exp(), "elbo_mean": mean, "elbo_cov": cov, "elbo_weight": weight,
                       "log_p": log_p, "log_q": log_q}
        self.train_steps += 1
        return pred
