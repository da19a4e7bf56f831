"""Robot models for the reach check: URDFs and per-maker joint conventions."""

from gluekit_plugins.checks.robots.models import (
    MODELS,
    OpwParams,
    RobotModel,
    generic_model,
    get_model,
    straight_flange_from_tcp,
)

__all__ = [
    "MODELS",
    "OpwParams",
    "RobotModel",
    "generic_model",
    "get_model",
    "straight_flange_from_tcp",
]
