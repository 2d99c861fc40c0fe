"""mmTransformer baseline (Table 1, row mmTransformer).

Liu, Zhang, Fang, Jiang, Zhou, "Multimodal Motion Prediction with Stacked
Transformers", CVPR 2021 (arXiv:2103.11624). Sizes follow the authors'
released model (``lib/models/TF_version/stacked_transformer.py``).
"""
from __future__ import annotations

import math

import torch
from torch import Tensor, nn
from torch_geometric.utils import to_dense_batch

from trajpred.contract import TrajectoryModel, check_current_state
from trajpred.errors import ConfigError
from trajpred.models.arguments import require_dropout, require_positive_int, require_positive
from trajpred.models.graph_encoder import NodeFeatureScaler
from trajpred.contract import Prediction

#: Divisor of the sample-frame position fed to the position embedding (m): the
#: scale of :data:`trajpred.models.graph_encoder.DEFAULT_FEATURE_SCALE`.
POSITION_SCALE: float = 50.0
#: Unit of the regression head's per-step velocity residual (m/s): one output
#: unit is ``dt * DISPLACEMENT_SPEED`` metres of displacement beyond constant velocity.
DISPLACEMENT_SPEED: float = 1.0
#: Gain on the Glorot init of the regression head's last layer.
REG_INIT_GAIN: float = 0.01


def _mlp(in_features: int, hidden: int, out_features: int) -> nn.Sequential:
    # The released model's embedding / fusion block: Linear, LayerNorm, ReLU, Linear.
    return nn.Sequential(nn.Linear(in_features, hidden), nn.LayerNorm(hidden), nn.ReLU(), nn.Linear(hidden, out_features))


def _sinusoid(length: int, d_model: int) -> Tensor:
    position = torch.arange(length, dtype=torch.float32)[:, None]
    freq = torch.exp(torch.arange(0, d_model, 2, dtype=torch.float32) * (-math.log(10000.0) / d_model))
    pe = torch.zeros(length, d_model)
    pe[:, 0::2] = torch.sin(position * freq)
    pe[:, 1::2] = torch.cos(position * freq)
    return pe


class MMTransformer(TrajectoryModel):
    r"""Stacked transformers with K learned trajectory proposals (mmTransformer).

    Pipeline (per agent ``i`` of a sample; every node of the batch is predicted):

    1. **Motion extractor** (temporal encoder-decoder transformer): the observed
       steps of agent ``i`` are embedded, get a sinusoidal encoding of their
       lag behind the last observed step, and pass a transformer encoder whose
       attention ignores the not-yet-observed steps (key padding mask from
       ``obs_mask``). A transformer decoder turns the ``K`` learned proposal
       queries (orthogonally initialised, shared by all agents) into ``K``
       proposal features by attending over that memory (same mask).
    2. Each proposal feature is fused with an embedding of the agent's current
       position (``fusion1`` of the released model).
    3. **Social constructor**: the ``K`` proposal features of an agent are
       flattened and embedded (``dist_emb``), fused with the position
       embedding, and a transformer encoder runs over the agents of the same
       sample: a dense ``[B, N_max, d]`` layout (``to_dense_batch``) with a key
       padding mask, so agents never attend to padding or to other samples.
    4. **Prediction head** (parallel heads on ``[social_i, proposal_ik]``):
       regression of ``T`` per-step velocity residuals on the last observed
       velocity, accumulated into offsets from the last observed position
       ``x[:, -1, :2]`` (adapted: a zero head is constant velocity, as for the
       other learned baselines, which matters on short CPU schedules); a confidence logit
       per proposal, softmax over the ``K`` proposals.

    Adapted to this data:

    * No HD map here, so the paper's map aggregator (lane transformer between
      the motion extractor and the social constructor) is omitted; the
      proposal features go straight to the social constructor. On roundabout
      data the sample frame is centred on the scene, so the position
      embedding carries the (fixed) scene geometry instead.
    * ``K = 6`` proposals by default: the authors' released model (and its
      Argoverse result) uses 6; the paper's full model uses 36 proposals in 6
      regions with region-based training (``num_proposals=36`` works too, at
      ~6x the proposal cost). Region-based training (assigning ground truth
      to a region by its endpoint, then winner-takes-all inside the region)
      is simplified to winner-takes-all over all proposals plus cross-entropy
      on the winner's confidence: the default loss
      :func:`~trajpred.models.losses.prediction_loss` applies exactly that
      (``masked_wta``) to a multi-modal prediction without covariance.
    * Inputs: the 9 contract features scaled by
      :class:`~trajpred.models.graph_encoder.NodeFeatureScaler` (heading as
      cos/sin, class and size appended), with positions taken relative to the
      agent's own last observed position (the paper's agent-centric,
      translation-invariant history); the position embedding gets the
      sample-frame position divided by 50 m.
    * Training on short CPU schedules (measured on sim_highway, 120 Adam steps):
      the regression unit is 1 m/s (``DISPLACEMENT_SPEED``; 10 m/s made one
      output unit 50 m at a 5 s horizon, gradient norms 30-14000), the last
      regression layer starts at 0.01x its Glorot init (``REG_INIT_GAIN``: the
      released init started at ADE 8.7 m vs 0.70 m for constant velocity), and
      the confidence head reads detached features. A transformer also wants a
      lower learning rate than the shared 2e-3 (5e-4 did far better).
    * Point predictor: no covariance (ANLL/FNLL blank, as in the seed paper);
      ``mean`` is the most confident proposal (the seed paper's protocol).

    Args:
        pred_len: future steps ``T``.
        dt: step length (s).
        node_features: node features per observed step (9).
        static_features: static features per agent (8).
        num_proposals: trajectory proposals ``K`` (6: released model; paper 36).
        d_model: transformer width (128, released model).
        d_ff: feed-forward width (256, released model).
        heads: attention heads (2, released model).
        motion_layers: encoder and decoder layers of the motion extractor (2).
        social_layers: encoder layers of the social constructor (2).
        pos_dim: width of the position embedding (64, released model).
        dist_dim: width of the flattened-proposal embedding (128, released model).
        head_hidden: hidden width of the regression / confidence heads (128).
        dropout: dropout in the transformers (0, released model).

    Shapes (A = batch.num_nodes, K = num_proposals, T = pred_len):
        forward(batch) -> ``Prediction`` with ``mean`` [A, T, 2] (most confident
        proposal), ``mode_mean`` [A, K, T, 2], ``mode_prob`` [A, K] (rows sum
        to one), ``cov`` None.
    """

    def __init__(
        self,
        *,
        pred_len: int,
        dt: float,
        node_features: int = 9,
        static_features: int = 8,
        num_proposals: int = 6,
        d_model: int = 128,
        d_ff: int = 256,
        heads: int = 2,
        motion_layers: int = 2,
        social_layers: int = 2,
        pos_dim: int = 64,
        dist_dim: int = 128,
        head_hidden: int = 128,
        dropout: float = 0.0,
    ) -> None:
        super().__init__()
        require_positive_int(
            pred_len=pred_len,
            num_proposals=num_proposals,
            d_model=d_model,
            d_ff=d_ff,
            heads=heads,
            motion_layers=motion_layers,
            social_layers=social_layers,
            pos_dim=pos_dim,
            dist_dim=dist_dim,
            head_hidden=head_hidden,
        )
        require_positive(dt=dt)
        if d_model % heads or d_model % 2:
            raise ConfigError(f"model.d_model={d_model}: must be even and divisible by model.heads={heads}")
        require_dropout(dropout=dropout)
        self.pred_len, self.dt, self.num_proposals, self.d_model = int(pred_len), float(dt), int(num_proposals), int(d_model)

        self.scaler = NodeFeatureScaler(in_features=node_features, static_features=static_features)
        self.embed = nn.Linear(self.scaler.out_features, d_model)

        def enc(n: int) -> nn.TransformerEncoder:
            layer = nn.TransformerEncoderLayer(d_model, heads, d_ff, dropout, batch_first=True, norm_first=True)
            return nn.TransformerEncoder(layer, n, norm=nn.LayerNorm(d_model), enable_nested_tensor=False)

        self.motion_encoder = enc(motion_layers)
        dec_layer = nn.TransformerDecoderLayer(d_model, heads, d_ff, dropout, batch_first=True, norm_first=True)
        self.motion_decoder = nn.TransformerDecoder(dec_layer, motion_layers, norm=nn.LayerNorm(d_model))
        self.social_encoder = enc(social_layers)

        self.pos_emb = _mlp(2, pos_dim, pos_dim)
        self.fusion1 = _mlp(d_model + pos_dim, d_model, d_model)
        self.dist_emb = _mlp(num_proposals * d_model, dist_dim, dist_dim)
        self.fusion2 = _mlp(dist_dim + pos_dim, d_model, d_model)

        self.reg_head = nn.Sequential(
            nn.Linear(2 * d_model, 2 * head_hidden),
            nn.LayerNorm(2 * head_hidden),
            nn.ReLU(),
            nn.Linear(2 * head_hidden, head_hidden),
            nn.Linear(head_hidden, pred_len * 2),
        )
        self.cls_head = nn.Sequential(
            nn.Linear(2 * d_model, 4 * d_model),
            nn.ReLU(),
            nn.Linear(4 * d_model, 2 * d_model),
            nn.Linear(2 * d_model, head_hidden),
            nn.Linear(head_hidden, 1),
        )
        self.query = nn.Parameter(torch.empty(num_proposals, d_model))
        # The released model: Glorot for every matrix, orthogonal proposal queries
        # (distinct queries from the start, so the proposals do not collapse).
        for p in self.parameters():
            if p.dim() > 1:
                nn.init.xavier_uniform_(p)
        nn.init.orthogonal_(self.query)
        # Start near constant velocity (small, distinct proposals; see the class docstring).
        with torch.no_grad():
            self.reg_head[-1].weight.mul_(REG_INIT_GAIN)
            self.reg_head[-1].bias.zero_()
        self.register_buffer("pe", _sinusoid(64, d_model), persistent=False)

    def _lag_encoding(self, t_obs: int) -> Tensor:
        # Encoding by lag behind the last observed step: the current state always
        # gets lag 0, whatever the history length (10 highway / 15 roundabout).
        pe = self.pe if t_obs <= self.pe.shape[0] else _sinusoid(t_obs, self.d_model).to(self.pe)
        return pe[:t_obs].flip(0)

    def forward(self, batch) -> Prediction:
        """Predict all nodes of a PyG ``Batch``/``Data`` following the sample contract."""
        x, obs_mask = batch.x, batch.obs_mask
        check_current_state(obs_mask)
        a, t_obs = x.shape[:2]
        last = x[:, -1, :2]
        # torch.where, not a product: unobserved steps must not matter even if non-finite.
        rel = torch.where(obs_mask[..., None], x, torch.zeros((), dtype=x.dtype, device=x.device))
        rel = torch.cat([rel[..., :2] - last[:, None], rel[..., 2:]], dim=-1)
        tokens = self.embed(self.scaler(rel, obs_mask, batch.static)) + self._lag_encoding(t_obs)

        pad = ~obs_mask
        memory = self.motion_encoder(tokens, src_key_padding_mask=pad)
        proposals = self.motion_decoder(self.query.expand(a, -1, -1), memory, memory_key_padding_mask=pad)

        pos = self.pos_emb(last / POSITION_SCALE)
        proposals = self.fusion1(torch.cat([proposals, pos[:, None].expand(-1, self.num_proposals, -1)], dim=-1))
        social_in = self.fusion2(torch.cat([self.dist_emb(proposals.flatten(1)), pos], dim=-1))
        dense, present = to_dense_batch(social_in, getattr(batch, "batch", None))
        social = self.social_encoder(dense, src_key_padding_mask=~present)[present]

        h = torch.cat([social[:, None].expand(-1, self.num_proposals, -1), proposals], dim=-1)
        steps = self.reg_head(h).view(a, self.num_proposals, self.pred_len, 2)
        # Displacements are residuals on the last observed velocity, so a zero head is
        # constant velocity, as for the other learned baselines (short CPU schedules).
        velocity = x[:, -1, 2:4][:, None, None] + DISPLACEMENT_SPEED * steps
        mode_mean = last[:, None, None] + velocity.cumsum(dim=2) * self.dt
        # Confidence on detached features: its cross-entropy must not reshape the trunk
        # that the (winner-takes-all) regression relies on.
        mode_prob = torch.softmax(self.cls_head(h.detach()).squeeze(-1), dim=-1)
        return Prediction.from_modes(mode_mean, mode_prob)
