"""params.yaml, dvc.yaml and the stage configs agree: one section per stage, strictly mapped."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest
import yaml

from motiontrans.config import from_mapping
from stages.cli import stage_modules

ROOT = Path(__file__).resolve().parents[1]


def _stage_configs() -> dict[str, type]:
    configs = {}
    for name in stage_modules():
        module = importlib.import_module(name)
        if hasattr(module, "PARAMS_SECTION"):
            configs[module.PARAMS_SECTION] = module.CONFIG_CLASS
    return configs


def test_every_params_section_maps_onto_its_stage_config() -> None:
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    configs = _stage_configs()
    assert set(params) == set(configs), "params.yaml sections and stage configs differ"
    for section, cls in configs.items():
        from_mapping(cls, params[section], where=f"params.yaml:{section}")


def test_dvc_stages_name_existing_params_sections() -> None:
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    dvc = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    for name, stage in dvc["stages"].items():
        body = stage.get("do", stage)
        for section in body.get("params", []):
            assert section in params, f"dvc stage {name} uses missing params section {section}"


@pytest.mark.parametrize("section", sorted(_stage_configs()))
def test_unknown_keys_in_a_section_are_rejected(section: str) -> None:
    from motiontrans.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown key"):
        from_mapping(_stage_configs()[section], {"no_such_key": 1}, where=section)
