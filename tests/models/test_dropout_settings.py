"""Every drop rate of the baselines is refused by its setting's name outside [0, 1) (one check: ``require_dropout``)."""
from __future__ import annotations

import pytest

from trajpred.errors import ConfigError
from trajpred.models.baselines.mmtransformer import MMTransformer
from trajpred.models.baselines.mtpgo import MTPGO
from trajpred.models.baselines.trajectron import Trajectron

CASES = [(MTPGO, "dropout"), (MMTransformer, "dropout"), (Trajectron, "rnn_dropout"), (Trajectron, "mlp_dropout")]


@pytest.mark.parametrize("cls,name", CASES)
@pytest.mark.parametrize("bad", [-0.1, 1.0, "0.2"])
def test_a_bad_drop_rate_is_refused_by_name(cls, name, bad) -> None:
    with pytest.raises(ConfigError, match=rf"model\.{name}=.*expected a number in \[0, 1\)"):
        cls(pred_len=12, dt=0.4, **{name: bad})
