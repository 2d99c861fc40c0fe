"""Each agent's heading frame (``model.agent_frame``, model study s20): hand-computed transforms and the
rotation invariance it gives the proposed model by construction."""
from __future__ import annotations

import functools
import math

import pytest
import torch

from support.batches import translated
from trajpred.data.augment import rotate_sample
from trajpred.errors import ConfigError
from trajpred.models.agent_frame import AgentFrame
from trajpred.models.control_decoder import GraphControlDecoder, NoGraphControlDecoder
from trajpred.models.dynamics import LinearSSMDynamics
from trajpred.models.encoders import MixedMambaEncoder
from trajpred.models.proposed import ProposedModel

PRED_LEN = 6


def _frame(heading: float, origin=(1.0, 2.0)) -> AgentFrame:
    h = torch.tensor([heading])
    return AgentFrame(origin=torch.tensor([origin]), cos=torch.cos(h), sin=torch.sin(h))


def test_vectors_and_states_turn_by_the_heading():
    f = _frame(math.pi / 2)
    torch.testing.assert_close(f.vectors_to_agent(torch.tensor([[0.0, 1.0]])), torch.tensor([[1.0, 0.0]]))
    torch.testing.assert_close(f.vectors_to_sample(torch.tensor([[1.0, 0.0]])), torch.tensor([[0.0, 1.0]]))
    # one step ahead 1 m along the heading (y), at 2 m/s along it
    torch.testing.assert_close(f.states_to_sample(torch.tensor([[[1.0, 0.0, 2.0, 0.0]]])),
                               torch.tensor([[[1.0, 3.0, 0.0, 2.0]]]))


def test_covariance_turns_with_the_frame():
    f = _frame(math.pi / 2)
    P = torch.diag(torch.tensor([1.0, 2.0, 3.0, 4.0]))[None, None]
    torch.testing.assert_close(f.covariances_to_sample(P), torch.diag(torch.tensor([2.0, 1.0, 4.0, 3.0]))[None, None])
    g = _frame(0.3)
    A = torch.randn(1, 4, 4, dtype=torch.float64)
    P = (A @ A.transpose(-1, -2) + torch.eye(4, dtype=torch.float64))[:, None]
    c, s = math.cos(0.3), math.sin(0.3)
    r = torch.tensor([[c, -s], [s, c]], dtype=torch.float64)
    T = torch.block_diag(r, r)
    gd = AgentFrame(origin=g.origin.double(), cos=g.cos.double(), sin=g.sin.double())
    torch.testing.assert_close(gd.covariances_to_sample(P)[0, 0], T @ P[0, 0] @ T.T)


def test_history_in_the_agent_frame_hand_computed():
    # the agent walks along +y (heading pi/2) from (1, 1) to (1, 2); its first step is masked
    x = torch.zeros(1, 3, 9)
    x[0, 1] = torch.tensor([1.0, 1.0, 0.0, 1.0, 0.5, 0.0, math.pi / 2, 0.2, 0.3])
    x[0, 2] = torch.tensor([1.0, 2.0, 0.0, 1.0, 0.0, 0.0, math.pi / 2, 0.2, 0.3])
    mask = torch.tensor([[False, True, True]])
    f = AgentFrame.from_history(x)
    torch.testing.assert_close(f.origin, torch.tensor([[1.0, 2.0]]))
    out = f.history_to_agent(x, mask)
    # 1 m behind, moving forward at 1 m/s; the acceleration 0.5 m/s^2 along x is to the agent's right;
    # the context stays as it is
    torch.testing.assert_close(out[0, 1], torch.tensor([-1.0, 0.0, 1.0, 0.0, 0.0, -0.5, 0.0, 0.2, 0.3]),
                               atol=1e-6, rtol=0)
    torch.testing.assert_close(out[0, 2], torch.tensor([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.2, 0.3]),
                               atol=1e-6, rtol=0)
    torch.testing.assert_close(out[0, 0], torch.zeros(9))  # masked stays zero
    # the relative heading is wrapped into [-pi, pi): -3 relative to 3 is 2 pi - 6
    x[0, 1, 6], x[0, 2, 6] = -3.0, 3.0
    out = AgentFrame.from_history(x).history_to_agent(x, mask)
    torch.testing.assert_close(out[0, 1, 6], torch.tensor(2 * math.pi - 6.0), atol=1e-6, rtol=0)


def _model(*, agent_frame: bool, graph: bool = True, dense_attention: bool = True, n_modes: int = 1,
           seed: int = 0) -> ProposedModel:
    torch.manual_seed(seed)
    decoder = (functools.partial(GraphControlDecoder, hidden=16, heads=2, stable=True, dense_attention=dense_attention)
               if graph else functools.partial(NoGraphControlDecoder, hidden=16, stable=True))
    return ProposedModel(
        encoder=functools.partial(MixedMambaEncoder, hidden=16, heads=2, relative=True, neighbours=False),
        decoder=decoder, dynamics=functools.partial(LinearSSMDynamics, structure="kinematic"),
        pred_len=PRED_LEN, dt=0.2, control_dim=8, relative_state=True, n_modes=n_modes, agent_frame=agent_frame,
    ).eval()


def _rotation(angle: float) -> torch.Tensor:
    c, s = math.cos(angle), math.sin(angle)
    return torch.tensor([[c, -s], [s, c]])


def _agents_keep_a_heading(batch):
    # the synthetic scenes' agents sit tens of metres apart: bring them within the distance weight's bandwidth
    batch.x[..., :2] *= 0.05
    batch.y[..., :2] *= 0.05
    return batch


def _loud_decoder(model: ProposedModel) -> ProposedModel:
    """At init the decoder's graph moves the mean by ~3e-5 m, below the invariance tolerance: amplify it so
    that an edge left in the sample frame shows (it then breaks the invariance by ~5e-2 m)."""
    g = torch.Generator().manual_seed(7)
    with torch.no_grad():
        model.decoder.B3.mul_(20.0)
        for p in model.decoder.gnn.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=g))
    return model


@pytest.mark.parametrize("graph,dense_attention,n_modes", [(True, True, 1), (True, False, 1), (False, True, 1),
                                                           (True, True, 3)])
def test_prediction_turns_with_a_turned_scene(graph, dense_attention, n_modes, scene_batch):
    model = _model(agent_frame=True, graph=graph, dense_attention=dense_attention, n_modes=n_modes)
    if graph:
        model = _loud_decoder(model)
    batch = _agents_keep_a_heading(scene_batch(3, seed=2, pred_len=PRED_LEN))
    angle = 2.1
    r = _rotation(angle)
    with torch.no_grad():
        base = model(batch)
        turned = model(rotate_sample(batch, angle, turn_ctx1=False))
    torch.testing.assert_close(turned.mean, base.mean @ r.T, atol=1e-4, rtol=0)
    torch.testing.assert_close(turned.cov, r @ base.cov @ r.T, atol=1e-5, rtol=1e-4)
    if n_modes > 1:
        torch.testing.assert_close(turned.mode_prob, base.mode_prob, atol=1e-6, rtol=0)
    # and it still moves with a translated scene
    shift = torch.tensor([37.0, -18.5])
    with torch.no_grad():
        moved = model(translated(batch, shift))
    torch.testing.assert_close(moved.mean - shift, base.mean, atol=1e-4, rtol=0)


def test_the_sample_frame_model_does_not_turn_with_the_scene(scene_batch):
    """The control for the test above: the same model in the sample frame is not invariant."""
    model = _model(agent_frame=False)
    batch = _agents_keep_a_heading(scene_batch(3, seed=2, pred_len=PRED_LEN))
    r = _rotation(2.1)
    with torch.no_grad():
        base, turned = model(batch), model(rotate_sample(batch, 2.1, turn_ctx1=False))
    assert (turned.mean - base.mean @ r.T).abs().max() > 1e-3


def test_dense_blocks_and_edge_list_turn_edges_into_the_same_frame(scene_batch):
    """Turning edges into the source's frame would be invariant too; the two paths agree only if both use the
    target's (the dense blocks' row i, the edge list's dst)."""
    batch = _agents_keep_a_heading(scene_batch(3, seed=2, pred_len=PRED_LEN))
    dense = _loud_decoder(_model(agent_frame=True, dense_attention=True))
    edges = _model(agent_frame=True, dense_attention=False)
    edges.load_state_dict(dense.state_dict())
    assert batch.x[:, -1, 6].abs().min() > 1e-3  # every frame turned
    with torch.no_grad():
        a, b = dense(batch), edges(batch)
    torch.testing.assert_close(a.mean, b.mean, atol=1e-5, rtol=0)
    torch.testing.assert_close(a.extras["u"], b.extras["u"], atol=1e-5, rtol=0)


@pytest.mark.parametrize("dense_attention", [True, False])
def test_with_every_heading_zero_the_agent_frame_is_the_sample_frame(dense_attention, scene_batch):
    """With all headings 0 every agent's frame is the sample frame moved to its position: the same weights
    give the same prediction, so the frame changes only the rotation."""
    batch = _agents_keep_a_heading(scene_batch(3, seed=5, pred_len=PRED_LEN))
    batch.x[..., 6] = 0.0
    with torch.no_grad():
        a = _model(agent_frame=True, dense_attention=dense_attention)(batch)
        b = _model(agent_frame=False, dense_attention=dense_attention)(batch)
    torch.testing.assert_close(a.mean, b.mean, atol=1e-5, rtol=0)
    torch.testing.assert_close(a.cov, b.cov, atol=1e-7, rtol=1e-5)


def test_agent_frame_needs_an_encoder_that_reads_only_the_agent():
    kw = dict(decoder=functools.partial(GraphControlDecoder, hidden=16, heads=2),
              dynamics=functools.partial(LinearSSMDynamics, structure="kinematic"), pred_len=4, dt=0.2,
              control_dim=8, agent_frame=True)
    enc = functools.partial(MixedMambaEncoder, hidden=16, heads=2, relative=True)
    with pytest.raises(ConfigError, match="agent_frame"):
        ProposedModel(encoder=functools.partial(enc, neighbours=True), relative_state=True, **kw)
    with pytest.raises(ConfigError, match="agent_frame"):
        ProposedModel(encoder=functools.partial(enc, neighbours=False), relative_state=False, **kw)


def _with_start_velocity(*, agent_frame: bool) -> ProposedModel:
    torch.manual_seed(0)
    return ProposedModel(
        encoder=functools.partial(MixedMambaEncoder, hidden=16, heads=2, relative=True, neighbours=False),
        decoder=functools.partial(GraphControlDecoder, hidden=16, heads=2, stable=True),
        dynamics=functools.partial(LinearSSMDynamics, structure="kinematic"),
        pred_len=PRED_LEN, dt=0.2, control_dim=8, relative_state=True, agent_frame=agent_frame,
        infer_start_velocity=True,
    ).eval()


@pytest.mark.parametrize("agent_frame", [False, True])
def test_inferred_start_velocity_starts_at_the_measured_one(agent_frame, scene_batch):
    """At init the correction is 0: the same weights without it give the same prediction."""
    model = _with_start_velocity(agent_frame=agent_frame)
    plain = _model(agent_frame=agent_frame)
    state = {k: v for k, v in model.state_dict().items()}
    state["encoder.head.weight"] = state["encoder.head.weight"][:8]
    state["encoder.head.bias"] = state["encoder.head.bias"][:8]
    plain.load_state_dict(state)
    assert model.encoder.head.weight[8:].abs().max() == 0
    batch = _agents_keep_a_heading(scene_batch(3, seed=2, pred_len=PRED_LEN))
    with torch.no_grad():
        torch.testing.assert_close(model(batch).mean, plain(batch).mean, atol=1e-6, rtol=0)


@pytest.mark.parametrize("agent_frame", [False, True])
def test_inferred_start_velocity_moves_the_first_step(agent_frame, scene_batch):
    """The first Euler step moves the position by ``dt v`` plus the control's share, which the correction leaves
    alone: a correction of 0.1 vel_scale along x (the agent's heading in its frame) moves the first position by
    exactly ``dt dv``."""
    model = _with_start_velocity(agent_frame=agent_frame)
    batch = _agents_keep_a_heading(scene_batch(3, seed=2, pred_len=PRED_LEN))
    with torch.no_grad():
        measured = model(batch).mean[:, 0]
        model.encoder.head.bias[8] = 0.1
        corrected = model(batch).mean[:, 0]
    dv = torch.zeros(batch.num_nodes, 2)
    dv[:, 0] = 0.1 * model.decoder.vel_scale
    if agent_frame:
        dv = AgentFrame.from_history(batch.x).vectors_to_sample(dv)
    torch.testing.assert_close(corrected - measured, 0.2 * dv, atol=1e-5, rtol=0)
