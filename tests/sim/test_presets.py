import pytest

from evaltool.errors import RegistryError
from evaltool.sim.presets import PRESETS, get_preset


def test_r2r_and_rxr_presets_hold_the_vln_ce_settings():
    r2r, rxr = get_preset("r2r"), get_preset("rxr")
    assert (r2r.rgb_width, r2r.rgb_height, r2r.depth_width, r2r.depth_height) == (224, 224, 256, 256)
    assert (r2r.min_depth, r2r.max_depth, r2r.turn_angle_deg, r2r.allow_sliding) == (0.0, 10.0, 15.0, True)
    assert (r2r.agent_radius, r2r.agent_height, r2r.camera_height, r2r.max_steps) == (0.1, 1.5, 1.5, 500)
    assert r2r.depth_intrinsics.fx == pytest.approx(128.0)  # HFOV 90: f = w / 2
    assert (rxr.depth_width, rxr.depth_height, rxr.min_depth, rxr.max_depth) == (640, 480, 0.5, 5.0)
    assert (rxr.turn_angle_deg, rxr.allow_sliding, rxr.agent_radius, rxr.agent_height) == (30.0, False, 0.18, 0.88)
    assert rxr.rgb_intrinsics.fx == pytest.approx(320.0 / 0.8243, rel=1e-3)  # tan(39.5 deg) = 0.8243
    assert PRESETS.names() == ["r2r", "rxr"]


def test_unknown_preset_lists_the_valid_ones():
    with pytest.raises(RegistryError, match="valid names: r2r, rxr; did you mean 'rxr'"):
        get_preset("rxx")
