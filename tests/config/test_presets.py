"""Presets: points on the speed-accuracy trade, with the documented precedence."""

import pytest

from conftest import CONFIGS
from warp_sph.config import PRESETS, load_config
from warp_sph.schema import ConfigError


@pytest.mark.parametrize("name", list(PRESETS))
def test_preset_sets_its_keys_over_the_file(name):
    config = load_config(CONFIGS / "kelvin_helmholtz.toml", overrides=[f"preset={name}"])
    expected = PRESETS[name]
    # A preset that names no kernel keeps the file's (the scene chose it for its dimension).
    assert config.smoothing.kernel == expected.get("smoothing.kernel", "quintic_spline")
    assert config.smoothing.h_mode == expected["smoothing.h_mode"]
    assert config.run.precision == expected["run.precision"]
    assert config.physics.viscosity.switch == expected["physics.viscosity.switch"]


def test_set_and_flags_beat_the_preset():
    config = load_config(CONFIGS / "sod.toml", overrides=["preset=accurate", "smoothing.kernel=cubic_spline"],
                         precision="float32")
    assert config.smoothing.kernel == "cubic_spline"
    assert config.run.precision == "float32"
    assert config.smoothing.h_mode == "adaptive"


def test_preset_never_enables_viscosity():
    data = {"scene": {"type": "sedov", "dimension": 2, "resolution": 8}, "time": {"t_end": 0.01}, "preset": "accurate"}
    config = load_config(data)
    assert config.physics.viscosity is None
    assert config.run.precision == PRESETS["accurate"]["run.precision"]


def test_unknown_preset_is_a_config_error():
    with pytest.raises(ConfigError, match="'preset' = 'turbo': must be one of 'fast', 'balanced', 'accurate'"):
        load_config(CONFIGS / "sod.toml", overrides=["preset=turbo"])
