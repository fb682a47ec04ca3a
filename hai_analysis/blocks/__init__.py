"""Blocks: the paper's five subsystems, interface protocols, trigger rules and parameters."""

from ._freeze import freeze
from ._interfaces import InterfaceProtocol, custom_protocol, direct, foh, zoh
from ._parameters import Parameter, ParameterSet
from ._subsystems import (
    CommanderInterface,
    CommanderTrust,
    PerformanceEstimation,
    StatusInterface,
    SystemDynamics,
)
from ._triggers import Signals, TriggerRule
from ._freeze import as_column, empty

__all__ = [
    "CommanderInterface",
    "CommanderTrust",
    "InterfaceProtocol",
    "Parameter",
    "ParameterSet",
    "PerformanceEstimation",
    "Signals",
    "StatusInterface",
    "SystemDynamics",
    "TriggerRule",
    "custom_protocol",
    "direct",
    "foh",
    "freeze",
    "zoh", "as_column", "empty",
]
