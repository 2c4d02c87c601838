"""Fusion config: paper.toml is the defaults; bad files fail with the key and the file named."""

from __future__ import annotations

import pytest

from fusion_core.config import (
    PAPER_CONFIG,
    FusionConfig,
    config_from_dict,
    config_to_dict,
    load_config,
    with_overrides,
)
from fusion_core.errors import ConfigError
from fusion_core.fusion.engine import class_priors


def test_paper_toml_is_the_paper_setup():
    config = load_config(PAPER_CONFIG)
    assert config == FusionConfig()
    assert config.matching.match_distance_m == 2.5
    assert config.decisions.score_rule == "prob_or"
    assert config.decisions.rescue and config.decisions.override
    assert set(class_priors(config)) >= {"Car", "Pedestrian", "Cyclist"}


def test_partial_file_keeps_other_defaults(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[matching]\nmatch_distance_m = 1.5\n[decisions]\nrescue = false\n")
    config = load_config(path)
    assert config.matching.match_distance_m == 1.5 and not config.decisions.rescue
    assert config.lifting == FusionConfig().lifting


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[matching]\nmatch_distance = 2.5\n", "unknown key 'matching.match_distance'"),
        ("[matchin]\n", "unknown key 'matchin'"),
        ('[matching]\nmatch_distance_m = "far"\n', "matching.match_distance_m: expected a number"),
        ("[decisions]\nrescue = 1\n", "decisions.rescue: expected a boolean, got 1"),
        ("[lifting]\nmin_points = 2.5\n", "lifting.min_points: expected an integer"),
        ('[decisions]\nscore_rule = "sum"\n', "decisions.score_rule: expected one of prob_or"),
        ('[matching]\ncompatible_classes = [["A"]]\n', "compatible_classes[0]: expected 2 values"),
        ("matching = 3\n", "matching: expected a table"),
        ("[lifting\n", "not a readable TOML file"),
    ],
)
def test_bad_config_names_file_and_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    assert str(caught.value).startswith(str(path))
    assert message in str(caught.value)


def test_missing_file_and_missing_prior(tmp_path):
    with pytest.raises(ConfigError, match="no such config file"):
        load_config(tmp_path / "none.toml")
    config = with_overrides(FusionConfig(), decisions={"classes": ["Car", "Tractor"]})
    with pytest.raises(ConfigError, match="no size prior for class 'Tractor'"):
        class_priors(config)


def test_dict_round_trip_and_relative_priors_path(tmp_path):
    config = with_overrides(FusionConfig(), matching={"match_distance_m": 3.5})
    assert config_from_dict(config_to_dict(config)) == config
    (tmp_path / "p.toml").write_text((PAPER_CONFIG.parent.parent / "class_priors.toml").read_text())
    path = tmp_path / "c.toml"
    path.write_text('class_priors = "p.toml"\n')
    assert load_config(path).class_priors == (tmp_path / "p.toml").resolve()
