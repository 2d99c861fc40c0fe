import math

import pytest
import torch
from torch_geometric.data import Batch

from support.training import optimiser_losses
from trajpred.data.sample import make_sample
from trajpred.errors import ConfigError
from trajpred.models.baselines.cslstm import CSLSTM, lstm_constant_input

PRED_LEN = 6
SMALL = dict(input_embedding=8, encoder_hidden=16, decoder_hidden=32, dyn_embedding=8, conv_channels=16, conv_3x1_channels=4)


def _model(seed=0, same_direction=True, cv_start=False, **kw):
    """A small CS-LSTM; unless ``cv_start``, its mean rows get random weights so the structure tests see the mean."""
    torch.manual_seed(seed)
    model = CSLSTM(pred_len=PRED_LEN, dt=0.2, same_direction=same_direction, **{**SMALL, **kw}).eval()
    if not cv_start:
        with torch.no_grad():
            model.op.weight[:2].normal_(0.0, 0.3)
            model.op.bias[:2].normal_(0.0, 0.1)
    return model


def _cv_sample(last_pos, vel, obs_len=5):
    """Agents in constant-velocity motion reaching ``last_pos [N, 2]`` at the last observed step."""
    last_pos, vel = torch.as_tensor(last_pos, dtype=torch.float32), torch.as_tensor(vel, dtype=torch.float32)
    n = last_pos.shape[0]
    t = torch.arange(-obs_len + 1, PRED_LEN + 1, dtype=torch.float32) * 0.2
    pos = last_pos[:, None] + vel[:, None] * t[None, :, None]
    heading = torch.atan2(vel[:, 1], vel[:, 0])[:, None].expand(n, t.numel())
    feat = torch.cat([pos, vel[:, None].expand_as(pos), torch.zeros_like(pos), heading[..., None], torch.zeros(n, t.numel(), 2)], -1)
    return make_sample(
        x=feat[:, :obs_len].clone(),
        obs_mask=torch.ones(n, obs_len, dtype=torch.bool),
        y=feat[:, obs_len:, :6].clone(),
        fut_mask=torch.ones(n, PRED_LEN, dtype=torch.bool),
        static=torch.zeros(n, 8),
        origin=torch.zeros(2),
        flip=torch.ones(2),
        meta=torch.zeros(3, dtype=torch.long),
    )


def _rotate(v, angle):
    c, s = math.cos(angle), math.sin(angle)
    return torch.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], -1)


@pytest.mark.parametrize("same_direction", [True, False])
def test_contract_shapes_and_spd_covariance(same_direction, scene_batch):
    batch = scene_batch(3, seed=5, obs_len=6, pred_len=PRED_LEN)
    assert not bool(batch.obs_mask.all())  # late entries present
    model = _model(same_direction=same_direction)
    pred = model(batch)
    a = batch.num_nodes
    assert pred.mean.shape == (a, PRED_LEN, 2) and pred.cov.shape == (a, PRED_LEN, 2, 2)
    assert pred.mode_mean is None and pred.samples is None and model.loss(pred, batch) is None
    assert torch.isfinite(pred.mean).all() and torch.isfinite(pred.cov).all()
    assert torch.equal(pred.cov, pred.cov.mT)
    assert torch.linalg.eigvalsh(pred.cov).min() > 0


@pytest.mark.parametrize("same_direction", [True, False])
def test_an_untrained_model_predicts_constant_velocity(same_direction):
    sample = _cv_sample([[0.0, 0.0], [6.0, 1.0]], [[1.3, 0.4], [-0.8, 1.1]])
    model = _model(same_direction=same_direction, cv_start=True)
    with torch.no_grad():
        pred = model(Batch.from_data_list([sample]))
    torch.testing.assert_close(pred.mean, sample.y[..., :2], atol=1e-5, rtol=0)


def test_paper_default_sizes():
    model = CSLSTM(pred_len=25, dt=0.2)
    assert model.grid_size == (13, 3) and model.cell_size == (4.57, 3.7)
    assert model.encoder.hidden_size == 64 and model.decoder.hidden_size == 128 and model.ip_emb.out_features == 32
    # 13 x 3 grid -> 3x3 conv -> 11 x 1 -> 3x1 conv -> 9 x 1 -> 2x1 pool (padded) -> 5 x 1, 16 filters
    assert model.soc_features == 80 and model.decoder.input_size == 80 + 32


@pytest.mark.parametrize("same_direction", [True, False])
def test_ground_truth_future_never_reaches_the_model(same_direction, scene_batch):
    batch = scene_batch(3, seed=1, obs_len=6, pred_len=PRED_LEN)
    model = _model(same_direction=same_direction)
    ref = model(batch)
    batch.y = torch.randn_like(batch.y) * 100
    batch.fut_mask = torch.zeros_like(batch.fut_mask)
    out = model(batch)
    assert torch.equal(out.mean, ref.mean) and torch.equal(out.cov, ref.cov)


@pytest.mark.parametrize("same_direction", [True, False])
def test_unobserved_steps_do_not_matter(same_direction, scene_batch):
    batch = scene_batch(3, seed=2, obs_len=6, pred_len=PRED_LEN)
    model = _model(same_direction=same_direction)
    ref = model(batch)
    hidden = ~batch.obs_mask
    assert hidden.sum() >= 3
    batch.x[hidden] = torch.randn(int(hidden.sum()), batch.x.shape[-1]) * 1e3
    out = model(batch)
    assert torch.equal(out.mean, ref.mean) and torch.equal(out.cov, ref.cov)


def test_samples_do_not_influence_each_other():
    # two samples whose agents sit in each other's grid cells if they were one scene
    s0 = _cv_sample([[0.0, 0.0], [8.0, 3.0]], [[20.0, 0.0], [22.0, 0.0]])
    s1 = _cv_sample([[0.0, 0.0], [-8.0, -3.0]], [[25.0, 0.0], [24.0, 0.0]])
    model = _model()
    ref = model(Batch.from_data_list([s0, s1]))
    s0.x[..., 0:2] += torch.tensor([5.0, 1.0])
    s0.x[1, :, 0] += 3.0  # also changes sample 0's own interaction
    out = model(Batch.from_data_list([s0, s1]))
    torch.testing.assert_close(out.mean[2:], ref.mean[2:], rtol=0, atol=0)
    torch.testing.assert_close(out.cov[2:], ref.cov[2:], rtol=0, atol=0)
    assert not torch.allclose(out.mean[:2], ref.mean[:2])


@pytest.mark.parametrize("angle", [0.0, math.pi / 2, 2.5])
def test_social_tensor_cells_by_hand(angle):
    """Neighbour 10 m ahead, 3 m left: cell (floor(10/4.57 + 6.5), floor(3/3.7 + 1.5)) = (8, 2) of the
    agent's grid; the agent is at (-10, -3) from the neighbour: cell (4, 0). With the heading frame the
    same holds in a scene rotated by any angle."""
    model = _model(same_direction=angle == 0.0)
    forward = torch.tensor([[0.0, 0.0], [10.0, 3.0]])
    sample = _cv_sample(_rotate(forward, angle), _rotate(torch.tensor([[20.0, 0.0], [20.0, 0.0]]), angle))
    hidden = torch.tensor([[1.0] + [0.0] * 15, [0.0, 1.0] + [0.0] * 14])
    grid = model.social_tensor(sample.x, hidden, sample.edge_index[:, sample.edge_time == sample.x.shape[1] - 1])
    assert grid.shape == (2, 16, 13, 3)
    expect = torch.zeros(2, 16, 13, 3)
    expect[0, 1, 8, 2] = 1.0  # agent 0's grid holds agent 1
    expect[1, 0, 4, 0] = 1.0
    assert torch.equal(grid, expect)


def test_neighbours_outside_the_grid_are_ignored():
    """Grid spans +-29.7 m along x and +-5.55 m along y: moving a neighbour from 40 to 60 m ahead,
    or to another lane 8 m aside, leaves the agent's prediction unchanged; moving it inside does not."""
    model = _model()
    vel = [[20.0, 0.0], [20.0, 0.0]]
    ref = model(_cv_sample([[0.0, 0.0], [40.0, 0.0]], vel))
    for far in ([60.0, 0.0], [10.0, 8.0]):
        out = model(_cv_sample([[0.0, 0.0], far], vel))
        torch.testing.assert_close(out.mean[0], ref.mean[0], rtol=0, atol=0)
    near = model(_cv_sample([[0.0, 0.0], [10.0, 0.0]], vel))
    assert not torch.allclose(near.mean[0], ref.mean[0])


def test_heading_frame_is_rotation_equivariant():
    last = torch.tensor([[3.0, 1.0], [12.0, 2.0], [-6.0, -3.0]])
    vel = torch.tensor([[8.0, 1.0], [9.0, -0.5], [7.0, 0.3]])
    model = _model(same_direction=False, seed=3)
    ref = model(_cv_sample(last, vel))
    angle = 2.2
    out = model(_cv_sample(_rotate(last, angle), _rotate(vel, angle)))
    torch.testing.assert_close(out.mean, _rotate(ref.mean, angle), rtol=1e-4, atol=1e-4)
    c, s = math.cos(angle), math.sin(angle)
    rot = torch.tensor([[c, -s], [s, c]])
    torch.testing.assert_close(out.cov, rot @ ref.cov @ rot.T, rtol=1e-4, atol=1e-4)


def test_constant_input_lstm_matches_nn_lstm():
    torch.manual_seed(0)
    cell = torch.nn.LSTMCell(5, 7)
    lstm = torch.nn.LSTM(5, 7, batch_first=True)
    lstm.load_state_dict({f"{k}_l0": v for k, v in cell.state_dict().items()})
    z = torch.randn(4, 5)
    torch.testing.assert_close(lstm_constant_input(cell, z, 6), lstm(z[:, None].expand(-1, 6, -1))[0])


@pytest.mark.parametrize("same_direction", [True, False])
def test_a_few_optimiser_steps_reduce_the_loss(same_direction, scene_batch):
    batch = scene_batch(4, seed=3, obs_len=6, pred_len=PRED_LEN, accel=0.5)
    model = _model(seed=1, same_direction=same_direction).train()
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses = {warmup: optimiser_losses(model, batch, opt, warmup=warmup) for warmup in (True, False)}  # MSE, then NLL
    assert losses[True][-1] < 0.7 * losses[True][0], losses[True]
    assert losses[False][-1] < losses[False][0] - 0.5, losses[False]


@pytest.mark.parametrize(
    "kw", [dict(pred_len=0), dict(dt=0.0), dict(grid_size=(4, 3)), dict(grid_size=(13, 2)), dict(cell_size=(4.57, 0.0)),
           dict(encoder_hidden=0), dict(node_features=3), dict(node_features=6, same_direction=False)]
)
def test_bad_settings_are_config_errors(kw):
    with pytest.raises(ConfigError):
        CSLSTM(**{"pred_len": PRED_LEN, "dt": 0.2, **kw})
