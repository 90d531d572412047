"""The structured config sections (pairint.config.build_section): an unknown key, a value of the wrong type
and one out of range each fail with one sentence naming the full dotted key, through the real entry points."""

import pytest
from omegaconf import OmegaConf

from pairint.cli import main
from pairint.config import ConfigError, load_config, save_config
from pairint.features.flow import FlowEstimator
from pairint.features.motion import Stage2FeatureConfig
from pairint.features.person_motion import PersonMotionTracker
from pairint.perception.iou_tracker import IouTracker


def _saved_demo_config(tmp_path, **generator):
    """conf/dataset.yaml for `pairint data demo`, saved as a run saves it, with generator keys replaced."""
    cfg = load_config("dataset", [f"data.root={tmp_path / 'demo'}"])
    for key, value in generator.items():
        cfg.data.generator[key] = value
    path = tmp_path / "config.yaml"
    save_config(cfg, path)
    return path


def test_unknown_key_is_refused_with_the_closest_dotted_key(tmp_path, capsys):
    saved = _saved_demo_config(tmp_path, frames_per_scen=8)
    assert main(["data", "demo", f"config={saved}"]) == 2
    err = capsys.readouterr().err
    assert "data.generator.frames_per_scen: unknown key; did you mean data.generator.frames_per_scene" in err
    assert not (tmp_path / "demo").exists()  # refused before anything was generated
    section = OmegaConf.to_container(load_config("infer").pipeline.tracker)
    with pytest.raises(ConfigError, match=r"pipeline\.tracker\.max_trakcs: unknown key; did you mean "
                                          r"pipeline\.tracker\.max_tracks\?"):
        IouTracker.from_config({**section, "max_trakcs": 5})


def test_a_bad_group_choice_names_the_choices_or_the_configs_that_have_the_group(capsys):
    assert main(["train", "stage1", "data=foo", "--check"]) == 2
    err = capsys.readouterr().err
    assert "data=foo: no such choice (conf/data/foo.yaml); one of cad, caviar, demo" in err
    assert "Config search path" not in err and "provider=" not in err
    # Stage 1 has no backbone: say whose choice it is, not Hydra's "+backbone=" (which nothing would read)
    with pytest.raises(ConfigError, match=r"backbone=mobilenetv3: conf/stage1.yaml has no backbone group; it is a "
                                          r"choice of conf/stage2.yaml"):
        load_config("stage1", ["backbone=mobilenetv3"])


def test_wrong_type_names_the_key_and_the_expected_type(tmp_path, capsys):
    saved = _saved_demo_config(tmp_path, n_scenes="many")
    assert main(["data", "demo", f"config={saved}"]) == 2
    assert "data.generator.n_scenes: expected an integer, got 'many'" in capsys.readouterr().err
    flow = OmegaConf.to_container(load_config("stage2").flow)
    with pytest.raises(ConfigError, match=r"^flow\.scale: expected a number, got 'abc'$"):
        FlowEstimator({**flow, "scale": "abc"})
    assert FlowEstimator({**flow, "scale": "0.25"}).cfg.scale == 0.25  # a number given as text is read


def test_value_out_of_range_names_the_key_and_the_range(tmp_path, capsys):
    assert main(["data", "demo", f"data.root={tmp_path / 'demo'}", "data.generator.n_scenes=-1"]) == 2
    assert "data.generator.n_scenes=-1 must be an integer >= 0" in capsys.readouterr().err
    features = load_config("stage2").features
    with pytest.raises(ConfigError, match=r"features\.person_motion\.hfov_deg=180\.0 must be a number in \(0, 180\)"):
        PersonMotionTracker(OmegaConf.merge(features, {"person_motion": {"hfov_deg": 180}}))
    with pytest.raises(ConfigError, match=r"features\.direction\.level_ratio=1\.0 must be a number > 1"):
        Stage2FeatureConfig.from_config(OmegaConf.merge(features, {"direction": {"level_ratio": 1.0}}))
