import pytest

from trajpred.errors import ConfigError
import numpy as np

from trajpred.models.arguments import (require_int_in, require_non_negative, require_optional_non_negative_int, require_positive,
                                       require_positive_int)


@pytest.mark.parametrize("bad", [0, -3, 1.5, True, "abc", "3", None])
def test_positive_int_rejects_with_the_name(bad):
    with pytest.raises(ConfigError, match=rf"model.hidden={bad}: expected a positive integer"):
        require_positive_int(pred_len=25, hidden=bad)


def test_positive_and_non_negative():
    require_positive_int(a=1, b=64)
    require_positive(dt=0.2, scale=1e-9)
    require_non_negative(weight=0.0)
    require_positive_int(a=np.int64(3))  # an integer of another numeric type
    with pytest.raises(ConfigError, match=r"^model.b=4.0: expected a positive integer$"):
        require_positive_int(b=4.0)  # a whole float is not a size: torch would refuse it later, unnamed
    for fn, bad in ((require_positive, 0.0), (require_positive, float("nan")), (require_non_negative, -1e-9),
                    (require_positive, "abc"), (require_non_negative, None), (require_positive, True)):
        with pytest.raises(ConfigError, match="model.x="):
            fn(ok=1.0, x=bad)


@pytest.mark.parametrize("override, named", [
    ("model.control_dim=0", "model.control_dim=0"),
    ("model.context_dim=-1", "model.context_dim=-1"),
    ("encoder.hidden=0", "encoder.hidden=0"),
    ("encoder.d_state=-2", "encoder.d_state=-2"),
    ("encoder.n_layers=0", "encoder.n_layers=0"),
    ("+decoder.hidden=0", "decoder.hidden=0"),
])
def test_the_proposed_model_names_its_bad_setting(override, named):
    """A bad size stops with the setting's own key (its config group), not a tensor error deep in a layer."""
    from hydra.utils import instantiate

    from trajpred.bench.model import compose_model_config
    from trajpred.errors import user_error

    cfg = compose_model_config(data="sim_highway", overrides=(override,))
    with pytest.raises(Exception) as caught:
        instantiate(cfg.model)
    assert str(user_error(caught.value)).startswith(named)


def test_group_names_the_key():
    with pytest.raises(ConfigError, match=r"^encoder.heads=0: expected a positive integer"):
        require_positive_int(group="encoder", hidden=32, heads=0)


def test_int_in_a_range_and_top_level_keys():
    require_int_in(0, 10, group="data", a=0, b=10)
    for bad in (-1, 11, 2.5, "x", False):
        with pytest.raises(ConfigError, match=rf"^data.n={bad}: expected an integer from 0 to 10$"):
            require_int_in(0, 10, group="data", n=bad)
    with pytest.raises(ConfigError, match=r"^seed=-3: expected an integer from 0 to 4294967295$"):
        require_int_in(0, 2**32 - 1, group="", seed=-3)


def test_optional_non_negative_int():
    require_optional_non_negative_int(group="averaging", a=None, b=0, c=np.int64(7))
    for bad in (-1, 2.0, "1", True):
        with pytest.raises(ConfigError, match=rf"^averaging.n={bad}: expected null or an integer >= 0$"):
            require_optional_non_negative_int(group="averaging", n=bad)
