"""The model contract: abstract parts refuse to be built half-way; a minimal model satisfies it."""
from __future__ import annotations

import pytest
import torch

from trajpred.contract import Prediction, TrajectoryModel
from trajpred.models.control_decoder import _ControlDecoder
from trajpred.models.dynamics import Dynamics, KoopmanDynamics, LinearSSMDynamics
from trajpred.models.encoders import _GraphSequenceEncoder


@pytest.mark.parametrize("abstract", [TrajectoryModel, Dynamics, _ControlDecoder, _GraphSequenceEncoder])
def test_abstract_parts_cannot_be_instantiated(abstract) -> None:
    with pytest.raises(TypeError, match="abstract"):
        abstract()


def test_a_minimal_model_meets_the_contract() -> None:
    class Still(TrajectoryModel):
        def forward(self, batch) -> Prediction:
            return Prediction(mean=batch.x[:, -1:, :2].expand(-1, 3, -1))

    model = Still()
    model.fit_offline([])  # optional: nothing to fit by default
    x = torch.arange(2 * 4 * 9, dtype=torch.float32).reshape(2, 4, 9)
    pred = model(type("B", (), {"x": x})())
    assert pred.mean.shape == (2, 3, 2) and pred.mean[1, 2].tolist() == x[1, -1, :2].tolist()


def test_both_dynamics_meet_the_dynamics_contract() -> None:
    s, u = torch.randn(3, 4), torch.randn(3, 5)
    for dyn in (LinearSSMDynamics(control_dim=5), KoopmanDynamics(control_dim=5)):
        nxt, jac = dyn.step_and_jacobian(s, u, 0.2)
        assert nxt.shape == (3, 4) and jac.shape == (3, 4, 4) and dyn.matrices()
