"""The multi-modal proposed model (``n_modes > 1``, model study s18): K controls, K rollouts, one mixture."""
from __future__ import annotations

import functools

import pytest
import torch

from support.batches import translated
from trajpred.errors import ConfigError
from trajpred.models.control_decoder import GraphControlDecoder
from trajpred.models.dense_gat import DenseBlocks
from trajpred.models.dynamics import KoopmanDynamics, LinearSSMDynamics
from trajpred.models.encoders import MixedMambaEncoder
from trajpred.models.losses import masked_mixture_nll, masked_wta, prediction_loss
from trajpred.models.proposed import ProposedModel, layout_ptr

PRED_LEN, D_U = 6, 8
FIELDS = ("x", "obs_mask", "static", "edge_index", "edge_time", "edge_attr")


def modal_model(n_modes: int, *, seed: int = 0, dense_attention: bool = True, zero_head: bool = False,
                context_dim: int = 0, koopman: bool = False) -> ProposedModel:
    torch.manual_seed(seed)
    return ProposedModel(
        encoder=functools.partial(MixedMambaEncoder, hidden=16, heads=2, relative=True, zero_head=zero_head),
        decoder=functools.partial(GraphControlDecoder, hidden=16, heads=2, stable=True,
                                  dense_attention=dense_attention),
        dynamics=(functools.partial(KoopmanDynamics, hidden=16, n_observables=8) if koopman
                  else functools.partial(LinearSSMDynamics, structure="kinematic")),
        pred_len=PRED_LEN, dt=0.2, control_dim=D_U, relative_state=True, n_modes=n_modes, context_dim=context_dim,
    )


@pytest.mark.parametrize("dense_attention,context_dim,koopman",
                         [(True, 0, False), (False, 0, False), (True, 4, False), (False, 4, False), (True, 0, True)])
def test_each_mode_is_the_rollout_of_its_own_control_on_the_unfolded_scene(dense_attention, context_dim, koopman,
                                                                           scene_batch):
    """Folding the modes into the batch (shifted edges, repeated blocks) changes nothing but which control
    starts the rollout: mode k equals one rollout of the scene from u_0^(k)."""
    k_modes = 3
    model = modal_model(k_modes, dense_attention=dense_attention, context_dim=context_dim, koopman=koopman).eval()
    batch = scene_batch(3, seed=4, obs_len=6, pred_len=PRED_LEN)
    a = batch.num_nodes
    with torch.no_grad():
        pred = model(batch)
        head = model.encoder(**{f: batch[f] for f in FIELDS})
        assert head.shape == (a, k_modes * D_U + k_modes + context_dim)
        context = head[:, head.shape[1] - context_dim:] if context_dim else None
        last = batch.edge_index[:, batch.edge_time == batch.x.shape[1] - 1]
        layout = DenseBlocks.from_ptr(layout_ptr(batch, batch.x))
        for k in range(k_modes):
            state, _, _, P = model._rollout(batch.x[:, -1, :4], head[:, k * D_U:(k + 1) * D_U], context, last,
                                            layout if layout.pays_off(last.shape[1]) else None)
            torch.testing.assert_close(pred.mode_mean[:, k], state[..., :2], rtol=0, atol=1e-5)
            torch.testing.assert_close(pred.mode_cov[:, k], P[..., :2, :2], rtol=1e-5, atol=1e-9)
    prob = torch.softmax(head[:, k_modes * D_U:k_modes * D_U + k_modes], dim=-1)
    torch.testing.assert_close(pred.mode_prob, prob)
    torch.testing.assert_close(pred.mode_prob.sum(1), torch.ones(a))
    best = prob.argmax(1)
    idx = torch.arange(a)
    torch.testing.assert_close(pred.mean, pred.mode_mean[idx, best], rtol=0, atol=0)
    torch.testing.assert_close(pred.cov, pred.mode_cov[idx, best], rtol=0, atol=0)
    assert pred.extras["u"].shape == (a, PRED_LEN, D_U) and pred.extras["P"].shape == (a, PRED_LEN, 4, 4)
    torch.testing.assert_close(pred.extras["state"][..., :2], pred.mean, rtol=0, atol=0)
    # the modes differ from each other (the check above could not pass with one mode copied K times)
    assert (pred.mode_mean[:, 0] - pred.mode_mean[:, 1]).abs().max() > 1e-3


def test_modal_model_is_translation_invariant(scene_batch):
    model = modal_model(3).eval()
    batch = scene_batch(3, seed=1)
    shift = torch.tensor([137.0, -58.5])
    with torch.no_grad():
        base, out = model(batch), model(translated(batch, shift))
    torch.testing.assert_close(out.mode_mean - shift, base.mode_mean, atol=1e-4, rtol=0)
    torch.testing.assert_close(out.mode_prob, base.mode_prob, atol=1e-6, rtol=0)


def test_modal_model_trains_with_the_mixture_objective_and_separates_two_futures(scene):
    """Two copies of one history, one future turning left and one right: after winner-takes-all training the
    two modes sit on the two futures, which no single mean can (its best is the average of both)."""
    from torch_geometric.data import Batch

    g = torch.Generator().manual_seed(3)
    base = scene(n_nodes=1, obs_len=6, pred_len=PRED_LEN, late={}, generator=g)
    t = torch.arange(1, PRED_LEN + 1, dtype=torch.float32)
    left, right = base.clone(), base.clone()
    for s, side in ((left, 1.0), (right, -1.0)):
        s.y = base.y.clone()
        s.y[0, :, 1] += side * 0.3 * t**2  # 0.3 m/step^2 sideways, either way
    batch = Batch.from_data_list([left, right] * 4)
    model = modal_model(2, seed=1)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    for _ in range(150):
        loss = prediction_loss(model(batch), batch.y, batch.fut_mask, warmup=True)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        pred = model(batch)
    err = (pred.mode_mean - batch.y[:, None, :, :2]).norm(dim=-1).mean(-1)  # [A, K]
    best_of_modes = err.min(1).values.mean()
    gap = (left.y[0, :, :2] - right.y[0, :, :2]).norm(dim=-1).mean() / 2  # a single mean's best ADE
    assert best_of_modes < 0.25 * gap
    # each future is won by a different mode
    assert err[0].argmin() != err[1].argmin()
    nll = masked_mixture_nll(pred, batch.y, batch.fut_mask)
    assert torch.isfinite(nll)
    assert torch.isclose(prediction_loss(pred, batch.y, batch.fut_mask, warmup=False), nll)
    assert torch.isclose(prediction_loss(pred, batch.y, batch.fut_mask, warmup=True),
                         masked_wta(pred, batch.y, batch.fut_mask))


def test_mode_count_errors():
    with pytest.raises(ConfigError, match="n_modes=0"):
        modal_model(0)
    with pytest.raises(ConfigError, match="zero_head=false"):
        modal_model(2, zero_head=True)
    modal_model(1, zero_head=True)  # one mode: the paper's zero-head start is fine
