"""Settings files and --set: every value range-checked on load, the file and the key named.

Covers the three files read by :mod:`fusion_core.settings`: the fusion config (and its
``--set`` overrides), the clusters detector's config and the class priors.
"""

from __future__ import annotations

import dataclasses
import tomllib
import typing
from pathlib import Path

import pytest

from fusion_core.cli import main
from fusion_core.config import (
    DEFAULT_CLASS_PRIORS,
    PAPER_CONFIG,
    FusionConfig,
    config_to_dict,
    load_config,
)
from fusion_core.errors import ConfigError
from fusion_core.fusion.priors import load_class_priors
from fusion_core.settings import constraint_of, from_dict, to_dict
from fusion_core.sources import lidar_source
from fusion_core.sources.clusters import ClassShape, ClustersConfig

# (SECTION.KEY, TOML value, what the message says is expected), one per kind of bad value
BAD_FUSION_VALUES = [
    ("lifting.cluster_eps_m", "-0.5", "a number > 0"),  # negative distance
    ("matching.match_distance_m", "0", "a number > 0"),  # zero distance
    ("matching.match_distance_m", "nan", "a finite number > 0"),
    ("decisions.rescue_min_score", "inf", "a finite number in [0, 1]"),
    ("decisions.rescue_min_score", "1.5", "a number in [0, 1]"),  # probability above 1
    ("decisions.override_max_overlap_iou", "-0.1", "a number in [0, 1]"),
    ("lifting.min_points", "-5", "an integer >= 1"),  # count
    ("refinement.cluster_min_samples", "0", "an integer >= 1"),
    ("lifting.cluster_tie_ratio", "5.0", "a number in (0, 1]"),  # ratio
    ("refinement.min_elongation", "0.5", "a number >= 1"),
    ("lifting.mask_erosion_px", "100000", "an integer in [0, 200]"),  # would allocate 37 GiB
    ("decisions.classes", "[]", "a non-empty array"),
    ("decisions.score_rule", '"sum"', "one of prob_or, max, mean, product"),
    (
        "decisions.lidar_score_calibration",
        "[[0.5, 0.1], [0.4, 0.2]]",  # raw scores decreasing
        "[raw, probability] pairs with raw scores increasing and probabilities in [0, 1]",
    ),
]


@pytest.mark.parametrize(("key", "value", "expected"), BAD_FUSION_VALUES)
def test_a_bad_value_in_a_config_file_names_the_file_and_the_key(tmp_path, key, value, expected):
    section, name = key.split(".")
    path = tmp_path / "bad.toml"
    path.write_text(f"[{section}]\n{name} = {value}\n")
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    assert str(caught.value).startswith(f"{path}: {key}: expected {expected}, got ")


@pytest.mark.parametrize(("key", "value", "expected"), BAD_FUSION_VALUES)
def test_a_bad_set_override_fails_before_anything_is_written(
    tmp_path, capsys, key, value, expected
):
    out = tmp_path / "out"
    # the config is checked before the dataset is opened: it need not exist
    args = ["run", str(tmp_path / "kitti"), "--camera", "x", "--lidar", "y", "--out", str(out)]
    assert main([*args, "--set", f"{key}={value}"]) == 2
    error = capsys.readouterr().err
    assert f"settings: {key}: expected {expected}, got " in error and error.count("\n") == 1
    assert not out.exists()


def test_the_message_shows_the_value_given(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[lifting]\nmin_points = -5\n[decisions]\nclasses = []\n")
    with pytest.raises(
        ConfigError, match=r"lifting\.min_points: expected an integer >= 1, got -5$"
    ):
        load_config(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("min_points = 0\n", "min_points: expected an integer >= 1, got 0"),
        ("max_depth_m = -50\n", "max_depth_m: expected a number > 0, got -50"),
        ("max_tall_fraction = nan\n", "max_tall_fraction: expected a finite number in [0, 1]"),
        ("ransac_iterations = 100000\n", "ransac_iterations: expected an integer in [1, 1000]"),
        ("grid_cells_m = [0.3, 0.0]\n", "grid_cells_m[1]: expected a number >= 0.01, got 0.0"),
        ("grid_cells_m = []\n", "grid_cells_m: expected a non-empty array, got []"),
        ("yaw_step_deg = 0.0001\n", "yaw_step_deg: expected a number in [0.1, 90]"),
        (
            "[classes.Car]\nheight_m = [2.0, 1.0]\n",
            "classes.Car.height_m: expected values in increasing order, got [2.0, 1.0]",
        ),
        (
            "[classes.Car]\ntypical_hwl_m = [1.5, 0.0, 3.9]\n",
            "classes.Car.typical_hwl_m[1]: expected a number > 0, got 0.0",
        ),
    ],
)
def test_a_bad_clusters_config_names_the_file_and_the_key(tmp_path, text, message):
    path = tmp_path / "clusters.toml"
    path.write_text(text)
    for load in (ClustersConfig.from_toml, lambda p: lidar_source(f"clusters:{p}")):
        with pytest.raises(ConfigError) as caught:
            load(path)
        assert str(caught.value).startswith(f"{path}: {message}")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("median_w_m = 1.630", "median_w_m = -1.63"), "Car.median_w_m: expected a number > 0"),
        (("spread_l_m = 0.445", "spread_l_m = nan"), "Car.spread_l_m: expected a finite number"),
        (("spread_l_m = 0.445", 'spread_l_m = "wide"'), "Car.spread_l_m: expected a number >= 0"),
        (("spread_l_m = 0.445\n", ""), "Car: expected a table with the keys"),
    ],
)
def test_a_bad_class_priors_file_names_the_file_and_the_key(tmp_path, change, message):
    text = DEFAULT_CLASS_PRIORS.read_text()
    assert change[0] in text
    path = tmp_path / "priors.toml"
    path.write_text(text.replace(change[0], change[1], 1))
    with pytest.raises(ConfigError) as caught:
        load_class_priors(path)
    assert str(caught.value).startswith(f"{path}: {message}")


@pytest.mark.parametrize("path", sorted((PAPER_CONFIG.parent).glob("*.toml")), ids=lambda p: p.name)
def test_the_shipped_configs_load_to_the_values_they_spell(path):
    """Each shipped config is the defaults with the file's values put in, read independently."""
    expected = config_to_dict(FusionConfig())
    for key, value in tomllib.loads(path.read_text()).items():
        if key in ("class_priors", "camera_rates", "lidar_rates"):
            expected[key] = str((path.parent / value).resolve()) if value else value
        else:
            expected[key].update(value)
    calibration = expected["decisions"]["lidar_score_calibration"]
    if isinstance(calibration, str):  # a score calibration file, its knots
        knots = tomllib.loads((path.parent / calibration).read_text())["lidar_score_calibration"]
        expected["decisions"]["lidar_score_calibration"] = knots
    assert config_to_dict(load_config(path)) == expected


def test_the_shipped_class_priors_load_to_the_values_they_spell():
    tables = tomllib.loads(DEFAULT_CLASS_PRIORS.read_text())
    priors = load_class_priors(DEFAULT_CLASS_PRIORS)
    assert set(priors) == set(tables) >= {"Car", "Pedestrian", "Cyclist"}
    for name, table in tables.items():
        assert priors[name].hwl_m == tuple(table[f"median_{d}_m"] for d in "hwl")
        assert priors[name].spread_hwl_m == tuple(table[f"spread_{d}_m"] for d in "hwl")


@pytest.mark.parametrize("kind", [FusionConfig, ClustersConfig], ids=lambda k: k.__name__)
def test_the_defaults_pass_their_own_checks(kind):
    assert from_dict(kind, to_dict(kind())) == kind()


def _numeric_fields(cls, prefix=""):
    """(key, constraint) of every field of a settings dataclass that holds numbers."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):
            yield from _numeric_fields(hint, f"{prefix}{f.name}.")
        elif typing.get_origin(hint) is dict:
            yield from _numeric_fields(typing.get_args(hint)[1], f"{prefix}{f.name}.NAME.")
        elif hint in (int, float) or {int, float} & set(_leaf_types(hint)):
            yield f"{prefix}{f.name}", constraint_of(f)


def _leaf_types(hint):
    args = typing.get_args(hint)
    return [t for a in args for t in (_leaf_types(a) if typing.get_args(a) else [a])]


@pytest.mark.parametrize(
    "kind", [FusionConfig, ClustersConfig, ClassShape], ids=lambda k: k.__name__
)
def test_every_numeric_setting_declares_its_range(kind):
    unchecked = [
        key
        for key, constraint in _numeric_fields(kind)
        if constraint is None or (constraint.bounds is None and constraint.check is None)
    ]
    assert unchecked == []


def test_a_priors_path_in_a_config_is_relative_to_it(tmp_path):
    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "c.toml"
    path.write_text('class_priors = "../p.toml"\n')
    assert load_config(path).class_priors == Path(tmp_path / "p.toml").resolve()
