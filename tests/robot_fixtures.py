"""Fake robots under tests/fixtures/robots, loaded without the lint pipeline so compiler
tests stay independent of it (test_cli_plan.py proves the stored MJCF facts equal the
pipeline's)."""

from __future__ import annotations

from pathlib import Path

import yaml

from openral_cfg.description.models import MjcfFacts, RobotDescription

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "robots"


def fixture_robot(name: str) -> tuple[RobotDescription, MjcfFacts | None]:
    folder = FIXTURES / name
    data = yaml.safe_load((folder / "robot.yaml").read_text(encoding="utf-8"))
    facts = folder / "mjcf_facts.json"
    mjcf = MjcfFacts.model_validate_json(facts.read_text()) if facts.exists() else None
    return RobotDescription.model_validate(data), mjcf
