"""The config loader: the repository's file, and every kind of bad input."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from robot.core.config import DEFAULT_CONFIG_PATH, Config, load_config, parse_override
from robot.core.errors import ConfigError


def _write(tmp_path: Path, data: dict) -> Path:
    p = tmp_path / "cfg.yaml"
    p.write_text(yaml.safe_dump(data), encoding="utf-8")
    return p


@pytest.fixture()
def raw() -> dict:
    return yaml.safe_load(DEFAULT_CONFIG_PATH.read_text())


def test_repository_config_loads(config: Config) -> None:
    assert config.limits.max_speed == pytest.approx(0.30)
    assert config.limits.max_turn_rate_deg == pytest.approx(10.0)
    assert config.body.radius * 2 == pytest.approx(0.65)
    assert config.rig.stereo.camera.width == 320


def test_config_is_frozen(config: Config) -> None:
    with pytest.raises(AttributeError):
        config.limits.max_speed = 1.0  # type: ignore[misc]


def test_unknown_key_names_file_and_key(tmp_path: Path, raw: dict) -> None:
    raw["limits"]["max_sped"] = 0.2
    path = _write(tmp_path, raw)
    with pytest.raises(ConfigError) as e:
        load_config(path)
    assert str(path) in str(e.value) and "limits.max_sped" in str(e.value)
    assert "unknown key" in str(e.value)


def test_unknown_section(tmp_path: Path, raw: dict) -> None:
    raw["lidar"] = {"range": 5}
    with pytest.raises(ConfigError, match=r"lidar: unknown key"):
        load_config(_write(tmp_path, raw))


def test_wrong_type(tmp_path: Path, raw: dict) -> None:
    raw["rig"]["stereo"]["camera"]["width"] = "wide"
    with pytest.raises(ConfigError, match=r"rig\.stereo\.camera\.width: expected an integer"):
        load_config(_write(tmp_path, raw))


def test_bool_is_not_a_number(tmp_path: Path, raw: dict) -> None:
    raw["limits"]["max_speed"] = True
    with pytest.raises(ConfigError, match=r"limits\.max_speed: expected a number"):
        load_config(_write(tmp_path, raw))


def test_out_of_range(tmp_path: Path, raw: dict) -> None:
    raw["limits"]["max_speed"] = -0.1
    with pytest.raises(ConfigError, match=r"limits\.max_speed: must be > 0"):
        load_config(_write(tmp_path, raw))


def test_missing_key(tmp_path: Path, raw: dict) -> None:
    del raw["body"]["radius"]
    with pytest.raises(ConfigError, match=r"body\.radius: missing required key"):
        load_config(_write(tmp_path, raw))


def test_bad_choice(tmp_path: Path, raw: dict) -> None:
    raw["base"]["kind"] = "roomba"
    with pytest.raises(ConfigError, match=r"base\.kind: must be one of"):
        load_config(_write(tmp_path, raw))


def test_wrong_list_length(tmp_path: Path, raw: dict) -> None:
    raw["rig"]["colour"]["position"] = [0.1, 0.2]
    with pytest.raises(ConfigError, match=r"rig\.colour\.position: expected a list of 3"):
        load_config(_write(tmp_path, raw))


def test_not_yaml(tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("limits: [unclosed\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(p)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.yaml")


def test_overrides_are_checked() -> None:
    cfg = load_config(overrides={"sim.seed": 7, "limits.max_speed": 0.2})
    assert cfg.sim.seed == 7 and cfg.limits.max_speed == pytest.approx(0.2)
    with pytest.raises(ConfigError, match=r"sim\.seed: must be >= 0"):
        load_config(overrides={"sim.seed": -1})
    with pytest.raises(ConfigError, match=r"sim\.sed: unknown key"):
        load_config(overrides={"sim.sed": 1})


def test_parse_override() -> None:
    assert parse_override("limits.max_speed=0.2") == ("limits.max_speed", 0.2)
    assert parse_override("sim.world=office") == ("sim.world", "office")
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        parse_override("limits.max_speed")
