"""The board in the config (issue 14 item 4): [firmware], validated like every other section and
emitted into board_config.h; its defaults are the documented ones of the two boards."""
from __future__ import annotations

import re

import numpy as np
import pytest

from codegen.boards import BOARDS
from codegen.config import Config, ConfigError, FirmwareConfig, load_config
from codegen.firmware import board_values, render_board_config

from helpers import PAPER, paper_text, run_cli, write_config


def _macros(text: str) -> dict[str, str]:
    return dict(re.findall(r"^#define (BOARD_\w+)\s+\((.*)\)\s*$", text, re.M))


def _with(tmp_path, body: str):
    """paper.toml with its [firmware] section's keys replaced/added by ``body`` (TOML lines)."""
    text = paper_text()
    keys = dict(line.split(" = ", 1) for line in body.strip().splitlines())
    for key in keys:
        text = re.sub(rf"^#? ?{key} = .*$\n", "", text, flags=re.M)
    text = text.replace("[firmware]\n", "[firmware]\n" + body.strip() + "\n", 1)
    return write_config(tmp_path, text)


def test_defaults_match_the_simulated_sensor():
    """The firmware's sensor span is the simulated sensor's: [plant] sensor_min .. + sensor_range."""
    cfg = load_config(PAPER)
    assert cfg.firmware == FirmwareConfig() == Config().firmware
    for name, board in BOARDS.items():
        v = board_values(cfg, board)
        span = v["gain"] * 2 ** v["adc_bits"]
        assert v["offset"] == cfg.plant.sensor_min, name
        assert span == pytest.approx(cfg.plant.sensor_range, rel=1e-12), name
        assert (v["core_hz"], v["timer_hz"]) == (board.core_hz, board.timer_hz)
        assert v["stroke_limit"] == pytest.approx(cfg.reference.offset + cfg.reference.amplitude + 0.005)
        assert v["stuck"] == 500 and v["slew"] == 600.0 and v["renorm"] == 16 and v["disable"] is False
    m = _macros(render_board_config(cfg, BOARDS["cortex-m4f"]).text)
    assert np.float32(m["BOARD_SENSOR_OFFSET_M"].rstrip("f")) == np.float32(-0.05)
    assert np.float32(m["BOARD_SENSOR_MIN_POSITION_M"].rstrip("f")) == np.float32(-0.05)   # [ranges] y
    assert np.float32(m["BOARD_SENSOR_MAX_POSITION_M"].rstrip("f")) == np.float32(0.2)
    assert m["BOARD_STROKE_LIMIT_M"] == "0.035f"   # consumed by the plausibility monitor


def test_keys_reach_board_config(tmp_path):
    cfg = load_config(_with(tmp_path, """
stuck_time = 0.25
stroke_limit = 0.04
sensor_offset = -0.1
sensor_counts_per_m = 200000.0
valve_slew = 0.0
valve_bar_per_volt = 0.7
disable_valve_on_fault = true
cycle_budget = 0.5
renorm_interval = 32
"""))
    fw = cfg.firmware
    assert (fw.stuck_time, fw.stroke_limit, fw.disable_valve_on_fault, fw.renorm_interval) == (0.25, 0.04, True, 32)
    m = _macros(render_board_config(cfg, BOARDS["cortex-m4f"]).text)
    assert m["BOARD_SENSOR_STUCK_SAMPLES"] == "250U"
    assert board_values(cfg, BOARDS["cortex-m4f"])["stroke_limit"] == 0.04
    assert m["BOARD_STROKE_LIMIT_M"] == "0.04f"
    assert m["BOARD_SENSOR_OFFSET_M"] == "-0.1f"
    assert np.float32(m["BOARD_SENSOR_GAIN_M_PER_COUNT"].rstrip("f")) == np.float32(1 / 200000.0)
    assert m["BOARD_VALVE_SLEW_BAR_PER_S"] == "0.0f" and m["BOARD_VALVE_BAR_PER_VOLT"] == "0.7f"
    assert m["BOARD_DISABLE_VALVE_ON_FAULT"] == "true"
    assert m["BOARD_CYCLE_BUDGET"] == "84000U"          # 50 % of 168000 cycles
    assert m["BOARD_TRAJ_RENORM_INTERVAL"] == "32U"
    # 0 s switches the stuck window off
    off = load_config(_with(tmp_path, "stuck_time = 0.0"))
    assert _macros(render_board_config(off, BOARDS["cortex-m0plus"]).text)["BOARD_SENSOR_STUCK_SAMPLES"] == "0U"


@pytest.mark.parametrize("body,field", [
    ("stuck_tme = 1.0", "firmware.stuck_tme"),
    ("stuck_time = -1.0", "firmware.stuck_time"),
    ("stroke_limit = 0.02", "firmware.stroke_limit"),
    ("sensor_counts_per_m = 0.0", "firmware.sensor_counts_per_m"),
    ("sensor_plausible = 0.5", "firmware.sensor_plausible"),
    ("sensor_plausible = -0.1", "firmware.sensor_plausible"),
    ("sensor_margin = -0.1", "firmware.sensor_margin"),
    ("sensor_max_rate = 0.0", "firmware.sensor_max_rate"),
    ("valve_dac_bits = 17", "firmware.valve_dac_bits"),
    ("valve_dac_bits = 12.5", "firmware.valve_dac_bits"),
    ("valve_vref = 0.0", "firmware.valve_vref"),
    ("valve_slew = -1.0", "firmware.valve_slew"),
    ("disable_valve_on_fault = 1", "firmware.disable_valve_on_fault"),
    ("core_clock_hz = 0", "firmware.core_clock_hz"),
    ("adc_channel = -1", "firmware.adc_channel"),
    ("dac_channel = 3", "firmware.dac_channel"),
    ("timer_clock_hz = 1.5e6", "firmware.timer_clock_hz"),
    ("cycle_budget = 1.5", "firmware.cycle_budget"),
    ("renorm_interval = 0", "firmware.renorm_interval"),
])
def test_bad_key_is_one_line_naming_it(tmp_path, capsys, body, field):
    cfg = _with(tmp_path, body)
    rc, _, err = run_cli(capsys, "firmware", "--config", cfg, "--out", tmp_path / "o")
    assert rc == 2 and err.count("\n") == 1 and err.startswith(f"esostc: error: {field}: "), err
    assert not (tmp_path / "o").exists()
    if body.startswith("stuck_tme"):
        assert "did you mean 'stuck_time'?" in err


@pytest.mark.parametrize("body,field,words", [
    ("core_clock_hz = 100000000", "firmware.core_clock_hz", "168000000 Hz"),
    ("adc_channel = 3", "firmware.adc_channel", "ADC input 0"),
    ("dac_channel = 2", "firmware.dac_channel", "DAC output 1"),
    ("timer_clock_hz = 42000000", "firmware.timer_clock_hz", "84000000 Hz"),
    ("stuck_time = 100.0", "firmware.stuck_time", "2..65535"),
    ("stroke_limit = 0.3", "firmware.stroke_limit", "span"),
    ("sensor_offset = 0.02", "firmware.sensor_offset", "plausible"),
    ("valve_bar_per_volt = 0.5", "controller.u_max", "firmware.valve_offset"),
])
def test_board_checks_name_the_key(tmp_path, body, field, words):
    cfg = load_config(_with(tmp_path, body))
    with pytest.raises(ConfigError) as exc:
        board_values(cfg, BOARDS["cortex-m4f"])
    assert exc.value.field == field and words in str(exc.value)
    assert "\n" not in str(exc.value)


def test_the_m0_board_takes_its_own_clocks(tmp_path):
    cfg = load_config(_with(tmp_path, "core_clock_hz = 64000000\ntimer_clock_hz = 1000000\nadc_channel = 0\n"
                                      "dac_channel = 1"))
    v = board_values(cfg, BOARDS["cortex-m0plus"])
    assert (v["core_hz"], v["timer_hz"]) == (64_000_000, 1_000_000)
    with pytest.raises(ConfigError) as exc:
        board_values(cfg, BOARDS["cortex-m4f"])
    assert exc.value.field == "firmware.core_clock_hz"
