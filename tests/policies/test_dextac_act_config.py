"""Registration, ablation yaml files and bad-input errors of dextac_act."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from dextac_policy_helpers import TINY
from lerobot.configs import PreTrainedConfig
from lerobot.policies.factory import make_policy

from lerobot_dextac.features import TACTILE_CAMERAS
from lerobot_dextac.policies.dextac_act import DextacActConfig, DextacFeatureError

CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs" / "policy"


def test_registered_with_lerobot_and_import_is_cheap():
    import lerobot_dextac  # noqa: F401

    assert PreTrainedConfig.get_choice_class("dextac_act") is DextacActConfig
    # Registration must not build torch models: the modeling module stays unimported; the processor
    # step is registered (saved pipelines name it).
    code = (
        "import sys, lerobot_dextac; "
        "from lerobot.processor import ProcessorStepRegistry; "
        "assert 'lerobot_dextac.policies.dextac_act.modeling_dextac_act' not in sys.modules; "
        "assert 'dextac_absolute_joint_actions' in ProcessorStepRegistry.list()"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


def test_paper_defaults():
    cfg = DextacActConfig()
    assert cfg.dim_model == 256 and cfg.vision_backbone == "resnet18"
    assert cfg.optimizer_lr == 1e-4 and cfg.optimizer_lr_backbone == 1e-4
    opt = cfg.get_optimizer_preset()
    assert type(opt).__name__ == "AdamConfig" and opt.weight_decay == 0.0
    assert cfg.use_vae and cfg.kl_weight == 10.0
    assert cfg.delta_q_actions and cfg.cameras[0] == "fixed_rgb" and len(cfg.cameras) == 7


@pytest.mark.parametrize(
    "name, expected",
    [
        ("dextac_act.yaml", dict(use_rgb=True, use_tactile=True, use_cop_correction=True)),
        ("dextac_act_no_cop.yaml", dict(use_rgb=True, use_tactile=True, use_cop_correction=False)),
        ("dextac_act_no_tactile.yaml", dict(use_rgb=True, use_tactile=False, use_force_correction=False)),
        ("dextac_act_no_rgb.yaml", dict(use_rgb=False, use_tactile=True)),
    ],
)
def test_ablation_yaml_files(name, expected):
    policy = yaml.safe_load((CONFIG_DIR / name).read_text())["policy"]
    assert policy["type"] == "dextac_act"
    fields = {k: v for k, v in policy.items() if k != "type"}
    cfg = DextacActConfig(**fields)  # every key is a real config field
    for key, value in expected.items():
        assert getattr(cfg, key) == value


def test_ablation_camera_sets():
    assert DextacActConfig(use_tactile=False).cameras == ("fixed_rgb",)
    assert DextacActConfig(use_rgb=False).cameras == TACTILE_CAMERAS
    with pytest.raises(ValueError, match="at least one camera"):
        DextacActConfig(use_rgb=False, use_tactile=False)
    with pytest.raises(ValueError, match="w/o Tactile"):
        DextacActConfig(use_tactile=False, state_includes_force_cop=True)
    with pytest.raises(ValueError, match="action_scale"):
        DextacActConfig(action_scale="bogus")


def test_dataset_without_force_cop_is_refused(dataset_without_force_cop):
    with pytest.raises(DextacFeatureError, match=r"thumb\.force_n") as err:
        make_policy(DextacActConfig(**TINY), ds_meta=dataset_without_force_cop.meta)
    assert "cop_x_mm" in str(err.value)


def test_dataset_without_tactile_images_is_refused(dataset_rgb_only):
    with pytest.raises(DextacFeatureError, match="observation.images.thumb_tactile_left"):
        make_policy(DextacActConfig(**TINY), ds_meta=dataset_rgb_only.meta)
    # The w/o-Tactile variant trains on such a dataset.
    policy = make_policy(DextacActConfig(**{**TINY, "use_tactile": False}), ds_meta=dataset_rgb_only.meta)
    assert list(policy.config.image_features) == ["observation.images.fixed_rgb"]


def test_image_size_mismatch_is_refused(dataset_small_images):
    with pytest.raises(DextacFeatureError, match=r"image_hw=\(48, 64\)") as err:
        make_policy(DextacActConfig(**TINY), ds_meta=dataset_small_images.meta)
    assert "observation.images.fixed_rgb" in str(err.value) and "(3, 32, 40)" in str(err.value)


@pytest.mark.parametrize(
    ("yaml_name", "mode"),
    [("dextac_act.yaml", "force_cop"), ("dextac_act_no_cop.yaml", "force"),
     ("dextac_act_no_tactile.yaml", "position"), ("dextac_act_no_rgb.yaml", "force_cop")],
)
def test_a_checkpoint_deploys_in_the_mode_its_flags_name_unless_told_otherwise(tmp_path, monkeypatch, yaml_name,
                                                                               mode):
    """The robot's and the env's controller default (from_policy) reads --policy.path's saved config, as the
    configs are built under lerobot-eval / lerobot-record / lerobot-rollout; an explicit mode wins."""
    import draccus

    from lerobot_dextac.envs.configs import DextacSyringeEnvConfig
    from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig

    policy = yaml.safe_load((CONFIG_DIR / yaml_name).read_text())["policy"]
    cfg = DextacActConfig(**{k: v for k, v in policy.items() if k != "type"})
    cfg.save_pretrained(tmp_path / "ckpt")  # config.json, as lerobot-train writes it
    monkeypatch.setattr(sys, "argv", ["lerobot-eval", f"--policy.path={tmp_path / 'ckpt'}"])
    assert draccus.parse(DextacSyringeEnvConfig, args=[]).controller.mode == mode
    assert draccus.parse(DextacSyringeEnvConfig, args=["--controller.cop_gain=2"]).controller.mode == mode
    assert draccus.parse(GexDextacConfig, args=[]).controller.mode == mode
    for told in ("position", "force", "force_cop"):
        assert draccus.parse(DextacSyringeEnvConfig, args=[f"--controller.mode={told}"]).controller.mode == told
        assert draccus.parse(GexDextacConfig, args=[f"--controller.mode={told}"]).controller.mode == told


def test_without_a_dextac_checkpoint_the_controller_runs_dextac(tmp_path, monkeypatch):
    import json

    import draccus

    from lerobot_dextac.controller.config_tactile_controller import TactileControllerConfig
    from lerobot_dextac.controller.tactile_controller import TactileController
    from lerobot_dextac.envs.configs import DextacSyringeEnvConfig

    monkeypatch.setattr(sys, "argv", ["lerobot-eval"])
    assert draccus.parse(DextacSyringeEnvConfig, args=[]).controller.mode == "force_cop"
    (tmp_path / "replay").mkdir()
    (tmp_path / "replay" / "config.json").write_text(json.dumps({"type": "dextac_replay"}))
    monkeypatch.setattr(sys, "argv", ["lerobot-eval", f"--policy.path={tmp_path / 'replay'}"])
    assert draccus.parse(DextacSyringeEnvConfig, args=[]).controller.mode == "force_cop"
    assert TactileController(TactileControllerConfig()).mode == "force_cop"  # nothing chose: DexTac
    with pytest.raises(ValueError, match="'auto'.*allowed: position, force, force_cop, from_policy"):
        TactileControllerConfig(mode="auto")
