"""Social LSTM baseline (Table 1, row S-LSTM)."""
from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from trajpred.contract import TrajectoryModel, check_current_state
from trajpred.errors import ConfigError
from trajpred.models.arguments import require_positive_int, require_positive
from trajpred.models.baselines.seq2seq import VELOCITY_SCALE, relative_history
from trajpred.models.baselines.social_grid import social_grid_project
from trajpred.models.graph_encoder import NodeFeatureScaler
from trajpred.contract import Prediction

#: Unit (m) of the relative positions fed to the motion embedding: 25 future
#: steps at highway speed (~150 m) stay O(1).
POSITION_SCALE: float = 50.0
#: Unit (m) of the per-step standard deviations; softplus(0) * 0.5 = 0.35 m.
SIGMA_SCALE: float = 0.5


class SocialLSTM(TrajectoryModel):
    r"""Social LSTM: per-agent LSTMs sharing hidden states through a social pooling grid.

    Alahi et al., "Social LSTM: Human Trajectory Prediction in Crowded Spaces",
    CVPR 2016 (eq. 1-4). One LSTM (weights shared by all agents) runs over each
    agent's observed and then predicted track. At step ``t`` agent ``i`` gets

    .. math::
        H_t^i(m, n, :) = \sum_{j \in N_i} 1_{mn}[p_t^j - p_t^i]\, h_{t-1}^j, \quad
        e_t^i = \mathrm{ReLU}(W_e m_t^i), \quad a_t^i = \mathrm{ReLU}(W_a H_t^i), \quad
        h_t^i = \mathrm{LSTM}(h_{t-1}^i, [e_t^i; a_t^i])

    and ``h_t^i`` gives a bivariate Gaussian (mean, sigma_x, sigma_y, rho) for the
    next step. Observed steps: ``N_i`` = the agents joined to ``i`` by edges with
    ``edge_time == t`` (same sample, both present). Prediction: the model feeds
    back its own predicted mean positions, and the neighbours are those of the
    last observed step at their *predicted* positions with their current hidden
    states; ``batch.y`` is never read. ``W_a H_t`` is computed per edge without
    building the mostly empty grid
    (:func:`~trajpred.models.baselines.social_grid.social_grid_project`, equal
    to ``social_grid_pool(...).flatten(1) @ W_a.T``).

    Adapted to this data (5 Hz vehicles, not 2.5 Hz pedestrians in pixels):

    - grid cells of ``cell_size`` = 4 m, about one vehicle footprint (car
      length ~4.5 m, lane width ~3.5-3.75 m), so that, as the paper's 4 px cells
      do for pedestrians, a cell rarely holds two agents and the sum pooling
      keeps neighbours apart; the paper's 8 x 8 grid then spans 32 m (+-16 m).
      The grid is axis-aligned with the sample frame, as in the paper;
    - the motion input ``m_t`` has two embeddings ``W_e`` feeding the one
      shared LSTM. Observed steps: every contract feature, as Seq2Seq gets
      them (``NodeFeatureScaler``: position relative to the last observed
      position ``p_0``, velocity, acceleration, heading as cos/sin, lane
      context ctx0/ctx1, static class/size). Rollout steps: only what the
      model predicts, the position relative to ``p_0`` and the velocity
      (displacement / dt), plus the static features. The paper's (x, y) alone
      (here x, y, vx, vy) left the model near constant velocity: acceleration,
      heading and lane context help announce a lane change (150 Adam
      steps, batch 32, MSE, val ADE 0.70 -> 0.45-0.49, Seq2Seq 0.38); a
      separate rollout embedding keeps the rollout from receiving features
      (acceleration, lane context) that it cannot predict consistently;
    - the mean displacement of future step ``k`` is
      :math:`\Delta t\,(v_0 + s\,o_k)` (``s`` = 10 m/s): a deviation from the
      last observed velocity, so training starts near constant velocity;
    - the paper's per-step Gaussian is that of one step given the previous
      position; rolled out on the mean, the position of step ``k`` has the sum
      of the step covariances up to ``k`` (independent increments), which is
      the reported ``cov`` (SPD, growing with the horizon).

    Args:
        pred_len: future steps ``T``.
        dt: step length (s).
        node_features: node features per observed step (9; all enter the
            observed-step embedding; x, y, vx, vy are the first four).
        static_features: static features per agent (8).
        feature_scale: per-feature divisors of the observed node features
            (``None``: the graph encoder's defaults, 9 features only).
        embedding: width of the motion and social embeddings (paper: 64).
        hidden: LSTM width (paper: 128).
        grid_size: cells per side of the pooling grid (paper: N_o = 8).
        cell_size: cell side (m); see above.

    Shapes (A = batch.num_nodes):
        forward(batch) -> Prediction with ``mean`` [A, T, 2] and ``cov`` [A, T, 2, 2].
    """

    def __init__(
        self,
        *,
        pred_len: int,
        dt: float,
        node_features: int = 9,
        static_features: int = 8,
        embedding: int = 64,
        hidden: int = 128,
        grid_size: int = 8,
        cell_size: float = 4.0,
        feature_scale: Sequence[float] | None = None,
    ) -> None:
        super().__init__()
        require_positive_int(pred_len=pred_len, embedding=embedding, hidden=hidden, grid_size=grid_size)
        if node_features < 4:
            raise ConfigError(f"model.node_features={node_features}: needs at least x, y, vx, vy")
        require_positive(dt=dt)
        require_positive(cell_size=cell_size)
        self.pred_len, self.dt = int(pred_len), float(dt)
        self.grid_size, self.cell_size = int(grid_size), float(cell_size)
        # observed steps: all contract features (positions relative to p_0)
        self.obs_scaler = NodeFeatureScaler(
            in_features=node_features, static_features=static_features, feature_scale=feature_scale
        )
        self.obs_embed = nn.Sequential(nn.Linear(self.obs_scaler.out_features, embedding), nn.ReLU())
        # rollout steps: the predicted position (relative to p_0) and velocity
        self.scaler = NodeFeatureScaler(
            in_features=4,
            static_features=static_features,
            feature_scale=(POSITION_SCALE, POSITION_SCALE, VELOCITY_SCALE, VELOCITY_SCALE),
            heading_index=-1,
            squash_indices=(),
        )
        self.motion_embed = nn.Sequential(nn.Linear(self.scaler.out_features, embedding), nn.ReLU())
        # W_a of eq. 3 on the flattened pool; applied per edge by social_grid_project
        self.social_embed = nn.Linear(grid_size * grid_size * hidden, embedding)
        self.cell = nn.LSTMCell(2 * embedding, hidden)
        self.head = nn.Linear(hidden, 5)  # mean (2), sigma raw (2), rho raw (1)
        # start at constant velocity with equal, uncorrelated step noise
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def _step(self, m: Tensor, present: Tensor, pos: Tensor, edges: Tensor, state):
        """One LSTM step on the embedded motion ``m`` [A, embedding] and the social tensor at ``pos``."""
        h, c = state
        w, b = self.social_embed.weight, self.social_embed.bias
        a = F.relu(social_grid_project(pos, edges, h, w, b, grid_size=self.grid_size, cell_size=self.cell_size))
        h_new, c_new = self.cell(torch.cat([m, a], dim=-1), (h, c))
        keep = present[:, None]
        return torch.where(keep, h_new, h), torch.where(keep, c_new, c)

    def _gaussian(self, h: Tensor, v0: Tensor) -> tuple[Tensor, Tensor]:
        out = self.head(h)
        disp = self.dt * VELOCITY_SCALE * (v0 + out[:, :2])
        sigma = SIGMA_SCALE * F.softplus(out[:, 2:4]) + 1e-3
        rho = 0.95 * torch.tanh(out[:, 4])
        off = rho * sigma[:, 0] * sigma[:, 1]
        cov = torch.stack([sigma[:, 0] ** 2, off, off, sigma[:, 1] ** 2], dim=-1).reshape(-1, 2, 2)
        return disp, cov

    def forward(self, batch) -> Prediction:
        x, obs_mask, static = batch.x, batch.obs_mask, batch.static
        check_current_state(obs_mask)
        n, t_obs = obs_mask.shape
        p0, v0 = x[:, -1, :2], x[:, -1, 2:4] / VELOCITY_SCALE
        h = x.new_zeros(n, self.cell.hidden_size)
        state = (h, torch.zeros_like(h))
        observed = self.obs_embed(self.obs_scaler(relative_history(x, obs_mask), obs_mask, static))
        for t in range(t_obs):
            edges = batch.edge_index[:, batch.edge_time == t]
            state = self._step(observed[:, t], obs_mask[:, t], x[:, t, :2], edges, state)
        # every node is present at the last observed step; these edges stay fixed in the rollout
        last_edges = batch.edge_index[:, batch.edge_time == t_obs - 1]
        everyone = torch.ones(n, dtype=torch.bool, device=x.device)
        pos, means, covs = p0, [], []
        for k in range(self.pred_len):
            disp, step_cov = self._gaussian(state[0], v0)
            pos = pos + disp
            means.append(pos)
            covs.append(step_cov)
            if k + 1 < self.pred_len:
                motion = torch.cat([pos - p0, disp / self.dt], dim=-1)
                m = self.motion_embed(self.scaler(motion[:, None], everyone[:, None], static)[:, 0])
                state = self._step(m, everyone, pos, last_edges, state)
        return Prediction(mean=torch.stack(means, dim=1), cov=torch.stack(covs, dim=1).cumsum(dim=1))
