"""CS-LSTM: LSTM encoder-decoder with convolutional social pooling (Table 1, row CS-LSTM)."""
from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from trajpred.errors import ConfigError
from trajpred.geometry import rotate
from trajpred.models.arguments import require_positive_int, require_positive
from trajpred.models.baselines.kinematic import constant_velocity
from trajpred.models.baselines.social_grid import social_grid_pool
from trajpred.contract import Prediction, TrajectoryModel

#: Indices of x, y, vx, vy and heading in the contract's node features.
_POS, _VEL, _ACC, _HEADING, _CONTEXT = slice(0, 2), slice(2, 4), slice(4, 6), 6, slice(7, 9)
#: m/s^2 per unit of the input accelerations.
ACCEL_SCALE = 3.0


def lstm_constant_input(cell: nn.LSTMCell, inputs: Tensor, steps: int) -> Tensor:
    """Run ``cell`` for ``steps`` steps on the same input at every step (zero initial state).

    The paper's decoders repeat one encoding as the input of every future step,
    so the input projection is computed once; on CPU this is about twice as fast
    as ``nn.LSTM`` on the repeated sequence (whose oneDNN backward dominates a
    training step) and gives the same function.

    Shapes:
        inputs: [A, cell.input_size]; returns [A, steps, cell.hidden_size].
    """
    proj = F.linear(inputs, cell.weight_ih, cell.bias_ih + cell.bias_hh)
    h = inputs.new_zeros(inputs.shape[0], cell.hidden_size)
    c = torch.zeros_like(h)
    out = []
    for _ in range(steps):
        i, f, g, o = (proj + h @ cell.weight_hh.T).chunk(4, dim=-1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
        h = torch.sigmoid(o) * torch.tanh(c)
        out.append(h)
    return torch.stack(out, dim=1)


class CSLSTM(TrajectoryModel):
    r"""Convolutional social pooling LSTM, uni-modal (no manoeuvre classes).

    From *Convolutional Social Pooling for Vehicle Trajectory Prediction*
    (Deo & Trivedi, CVPR Workshops 2018). Each agent's history passes an input
    embedding and an LSTM encoder. The encoder states of the agents around an
    agent at the last observed step are placed into a social tensor, a
    ``n_long x n_lat`` grid centred on it (13 x 3 in the paper: 15 ft long cells,
    one lane wide). Two convolutions (3x3, 64 filters; 3x1, 16 filters) and a
    2x1 max-pool summarise it; the result, concatenated with the agent's own
    (dynamics-embedded) encoding, is fed at every future step to an LSTM
    decoder that outputs a bivariate Gaussian
    :math:`(\mu_x, \mu_y, \sigma_x, \sigma_y, \rho)` per step. Activations are
    leaky ReLU (slope 0.1) as in the reference code. The manoeuvre-conditioned
    variant (lateral/longitudinal classes) is not implemented.

    Adapted to this data:

    - Every node of a sample is predicted (the paper predicts one target); each
      agent gets its own grid. Neighbours are the sample's edges at the last
      observed step (``edge_time == T_obs - 1``), so agents of different samples
      never meet; neighbours outside the grid are dropped, as in the paper.
    - Grid frame. With ``same_direction`` (highway: every agent of a sample
      travels towards +x of the sample frame) the grid axes are the sample
      frame's, x longitudinal and y lateral, as in the paper's highway frame;
      heading is not used because a lane change's yaw of a few degrees would
      shift far cells by half a lane. Without it (roundabout, intersection: the
      sample frame is the scene's, agents drive in every direction) each agent's
      grid, input history and output are rotated into its own heading at the
      last observed step (x forward, y left), so "ahead" and "beside" keep their
      meaning and the model is rotation invariant. The paper's cell sizes are
      kept there: 3.7 m is about one roundabout lane, 4.57 m about a car.
    - Inputs are the history's offsets to the agent's last observed position
      (the paper: offsets to the target's current position), its velocity and
      acceleration, all in the grid frame and divided by fixed scales, not raw
      feet, plus the two context features (``asinh``) and the static
      class/size features. The paper feeds x, y only; every learned model here
      gets the contract's features, which also condition short CPU trainings.
      Masked (not yet observed) steps leave the encoder state untouched.
    - The decoder predicts velocity residuals (times ``vel_scale``), integrated
      and added to the constant-velocity extrapolation of the last observed
      state (adapted, as for every learned baseline here: the mean's output
      rows start at zero, so an untrained model predicts constant velocity,
      and integrated residuals trained clearly faster than position
      offsets); standard deviations are ``softplus`` (the paper:
      ``exp``) plus ``min_std``, ``rho = (1 - 1e-3) tanh``, so the covariance
      is SPD and the NLL cannot overflow.

    Args:
        pred_len: future steps ``T``.
        dt: step length (s); kept for the common constructor, the network is
            discrete-time.
        node_features: node features per observed step (at least x, y, vx, vy;
            heading at index 6 without ``same_direction``).
        static_features: static features per agent (class one-hot, width,
            length), appended to every step's input.
        input_embedding: input embedding width (paper: 32).
        encoder_hidden: LSTM encoder width (paper: 64).
        decoder_hidden: LSTM decoder width (paper: 128).
        dyn_embedding: embedding of the agent's own encoding (paper: 32).
        conv_channels: filters of the 3x3 social convolution (paper: 64).
        conv_3x1_channels: filters of the 3x1 social convolution (paper: 16).
        grid_size: ``(n_long, n_lat)`` cells (paper: 13 x 3).
        cell_size: ``(long, lat)`` cell extent in metres (paper: 15 ft = 4.57 m,
            one lane ~ 3.7 m).
        same_direction: all agents travel towards +x of the sample frame
            (``data.same_direction``); False rotates into each agent's heading.
        offset_scale: metres per unit of the input offsets and output standard deviations.
        vel_scale: m/s per unit of the input velocities and of the output velocity residuals.
        min_std: floor of the predicted standard deviations (m).

    Shapes (A = batch.num_nodes):
        forward(batch) -> Prediction with ``mean`` [A, T, 2] and ``cov``
        [A, T, 2, 2] in the sample frame.
    """

    def __init__(
        self,
        *,
        pred_len: int,
        dt: float,
        node_features: int = 9,
        static_features: int = 8,
        input_embedding: int = 32,
        encoder_hidden: int = 64,
        decoder_hidden: int = 128,
        dyn_embedding: int = 32,
        conv_channels: int = 64,
        conv_3x1_channels: int = 16,
        grid_size: Sequence[int] = (13, 3),
        cell_size: Sequence[float] = (4.57, 3.7),
        same_direction: bool = True,
        offset_scale: float = 10.0,
        vel_scale: float = 10.0,
        min_std: float = 0.01,
    ) -> None:
        super().__init__()
        require_positive_int(
            pred_len=pred_len,
            input_embedding=input_embedding,
            encoder_hidden=encoder_hidden,
            decoder_hidden=decoder_hidden,
            dyn_embedding=dyn_embedding,
            conv_channels=conv_channels,
            conv_3x1_channels=conv_3x1_channels,
        )
        require_positive(dt=dt, offset_scale=offset_scale, vel_scale=vel_scale, min_std=min_std)
        grid = tuple(int(v) for v in grid_size)
        if len(grid) != 2 or grid[0] < 5 or grid[1] < 3:
            raise ConfigError(
                f"model.grid_size={list(grid_size)}: expected (n_long >= 5, n_lat >= 3), what the 3x3 and 3x1 convolutions need"
            )
        cells = tuple(float(v) for v in cell_size)
        if len(cells) != 2 or min(cells) <= 0:
            raise ConfigError(f"model.cell_size={list(cell_size)}: expected two positive lengths (m)")
        need = 4 if same_direction else _HEADING + 1
        if node_features < need:
            raise ConfigError(
                f"model.node_features={node_features}: CS-LSTM needs x, y, vx, vy"
                + ("" if same_direction else " and the heading (index 6)")
            )
        self.pred_len, self.dt = int(pred_len), float(dt)
        self.grid_size, self.cell_size = grid, cells
        self.same_direction = bool(same_direction)
        self.offset_scale, self.vel_scale, self.min_std = float(offset_scale), float(vel_scale), float(min_std)

        n_inputs = 4 + (4 if node_features >= _CONTEXT.stop else 0) + static_features
        self.ip_emb = nn.Linear(n_inputs, input_embedding)
        self.encoder = nn.LSTMCell(input_embedding, encoder_hidden)
        self.dyn_emb = nn.Linear(encoder_hidden, dyn_embedding)
        self.soc_conv = nn.Conv2d(encoder_hidden, conv_channels, 3)
        self.conv_3x1 = nn.Conv2d(conv_channels, conv_3x1_channels, (3, 1))
        self.soc_maxpool = nn.MaxPool2d((2, 1), padding=(1, 0))
        # grid after the convolutions: (n_long - 4) x (n_lat - 2), then the pool halves n_long (13 -> 9 -> 5)
        n_long = (grid[0] - 4) // 2 + 1
        self.soc_features = conv_3x1_channels * n_long * (grid[1] - 2)
        self.decoder = nn.LSTMCell(self.soc_features + dyn_embedding, decoder_hidden)
        self.op = nn.Linear(decoder_hidden, 5)
        # the mean's rows start at 0: an untrained model predicts constant velocity exactly, as every learned row
        # here does (PyTorch's default init gave residuals of O(0.1) x vel_scale, about 1 m/s: metres for walkers)
        with torch.no_grad():
            self.op.weight[:2].zero_()
            self.op.bias[:2].zero_()

    def _frame(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """cos, sin of each agent's grid-frame angle in the sample frame ([A] each)."""
        if self.same_direction:
            ones = x.new_ones(x.shape[0])
            return ones, torch.zeros_like(ones)
        h = x[:, -1, _HEADING]
        return torch.cos(h), torch.sin(h)

    def encode(self, x: Tensor, obs_mask: Tensor, static: Tensor) -> Tensor:
        """LSTM encoder states at the last observed step, ``[A, encoder_hidden]``."""
        cos, sin = self._frame(x)
        last = x[:, -1:, _POS]
        # the grid frame's axes: x along the agent's travel, so the same weights serve every heading
        rel = rotate(x[..., _POS] - last, cos[:, None], -sin[:, None]) / self.offset_scale
        vel = rotate(x[..., _VEL], cos[:, None], -sin[:, None]) / self.vel_scale
        parts = [rel, vel]
        if x.shape[-1] >= _CONTEXT.stop:
            # the rest of the contract's features, as every learned model here gets them
            acc = rotate(x[..., _ACC], cos[:, None], -sin[:, None]) / ACCEL_SCALE
            parts += [acc, torch.asinh(x[..., _CONTEXT])]
        parts.append(static[:, None].expand(-1, x.shape[1], -1))
        mask = obs_mask.unsqueeze(-1)
        # where, not multiply: a NaN at a masked step must not reach the gradients
        feats = torch.where(mask, torch.cat(parts, dim=-1), 0.0)
        emb = F.leaky_relu(self.ip_emb(feats), 0.1)
        h = x.new_zeros(x.shape[0], self.encoder.hidden_size)
        c = torch.zeros_like(h)
        for t in range(x.shape[1]):
            h_new, c_new = self.encoder(emb[:, t], (h, c))
            # agents that enter late keep the zero state until their first observed step
            h = torch.where(mask[:, t], h_new, h)
            c = torch.where(mask[:, t], c_new, c)
        return h

    def social_tensor(self, x: Tensor, hidden: Tensor, edge_index: Tensor) -> Tensor:
        """Neighbours' encoder states on each agent's grid, ``[A, H, n_long, n_lat]``.

        ``edge_index`` (src = neighbour, dst = agent) holds the neighbour pairs
        at the last observed step; positions are ``x[:, -1, :2]``.
        """
        heading = None if self.same_direction else x[:, -1, _HEADING]
        grid = social_grid_pool(
            x[:, -1, _POS], edge_index, hidden, grid_size=self.grid_size, cell_size=self.cell_size, heading=heading
        )
        return grid.permute(0, 3, 1, 2)

    def forward(self, batch) -> Prediction:
        """Predict all nodes of a PyG ``Batch``/``Data`` following the sample contract."""
        x, obs_mask = batch.x, batch.obs_mask
        n_steps = x.shape[1]
        hidden = self.encode(x, obs_mask, batch.static)
        last_edges = batch.edge_index[:, batch.edge_time == n_steps - 1]
        soc = self.social_tensor(x, hidden, last_edges)
        soc = F.leaky_relu(self.soc_conv(soc), 0.1)
        soc = self.soc_maxpool(F.leaky_relu(self.conv_3x1(soc), 0.1)).flatten(1)
        enc = torch.cat([soc, F.leaky_relu(self.dyn_emb(hidden), 0.1)], dim=-1)
        h_dec = lstm_constant_input(self.decoder, enc, self.pred_len)
        out = self.op(h_dec)  # [A, T, 5]

        cos, sin = self._frame(x)
        cos, sin = cos[:, None], sin[:, None]
        # Integrated velocity residuals: offsets that grow smoothly with the horizon from a bounded LSTM output.
        residual = self.dt * rotate(out[..., 0:2] * self.vel_scale, cos, sin).cumsum(dim=1)
        mean = constant_velocity(x, pred_len=self.pred_len, dt=self.dt) + residual
        std = F.softplus(out[..., 2:4]) * self.offset_scale + self.min_std
        rho = (1.0 - 1e-3) * torch.tanh(out[..., 4])
        sx, sy = std[..., 0], std[..., 1]
        off = rho * sx * sy
        cov = torch.stack([torch.stack([sx * sx, off], -1), torch.stack([off, sy * sy], -1)], -2)
        if not self.same_direction:
            rot = torch.stack([torch.stack([cos, -sin], -1), torch.stack([sin, cos], -1)], -2)  # [A, 1, 2, 2]
            cov = rot @ cov @ rot.mT
            cov = 0.5 * (cov + cov.mT)  # exactly symmetric after the rotation's rounding
        return Prediction(mean=mean, cov=cov)
