"""Pre/post processors of ``dextac_replay``: identity apart from LeRobot's standard rename, batch and
device steps (lerobot-eval overrides ``rename_observations_processor`` and ``device_processor`` by
name, so those steps must exist)."""

from __future__ import annotations

from typing import Any

from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    RenameObservationsProcessorStep,
)
from lerobot.processor.factory import make_policy_processor_pipelines

from .configuration_dextac_replay import DextacReplayConfig


def make_dextac_replay_pre_post_processors(
    config: DextacReplayConfig, dataset_stats: dict | None = None
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]], PolicyProcessorPipeline[PolicyAction, PolicyAction]
]:
    del dataset_stats  # no normalisation: the taught actions are stored in env units
    return make_policy_processor_pipelines(
        input_steps=[
            RenameObservationsProcessorStep(rename_map={}),
            AddBatchDimensionProcessorStep(),
            DeviceProcessorStep(device=config.device),
        ],
        output_steps=[DeviceProcessorStep(device="cpu")],
    )
