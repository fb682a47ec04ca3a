"""The table of built-in models (:data:`MODELS`), each a :class:`~._builtin_model.BuiltinModel`."""

from __future__ import annotations

from typing import Mapping

from ._builtin_model import BuiltinModel

__all__ = ["MODELS"]


def _registry() -> dict[str, BuiltinModel]:
    from ._search_rescue_hooks import SEARCH_AND_RESCUE
    from ._tabuada_loop import TABUADA_MISSIONS, TabuadaConfig, tabuada_initial_state, tabuada_loop

    tabuada = BuiltinModel(
        "tabuada2007", "the classical one-sampler event-triggered loop of Tabuada (2007) as a ClosedLoop "
        "(tau parameter 'tau')", TabuadaConfig, tabuada_loop, tabuada_initial_state, tuple(TABUADA_MISSIONS),
        certifiable="one-sampler linear certificate (closed form and tight P(eta)), identical to the linear-loop path")
    from ._hover_trust import HOVER_TRUST_MISSIONS, HoverTrustConfig, hover_trust_initial_state, hover_trust_loop
    from ._linear_hai import LINEAR_HAI_MISSIONS, LinearHAIConfig, linear_hai_initial_state, linear_hai_loop

    linear = BuiltinModel(
        "linear_hai", "a linear five-state human-autonomy loop (vehicle, performance, trust with momentum; tau "
        "parameters 'h_status' and 'h_intervention')", LinearHAIConfig, linear_hai_loop, linear_hai_initial_state,
        tuple(LINEAR_HAI_MISSIONS),
        certifiable="two-sampler small-gain certificate at its equilibrium (dense blocks; linear, so exact)")
    hover = BuiltinModel(
        "hover_trust", "the paper's commander chain with an asymmetric 'quick to lose, slow to gain' trust, on a "
        "hovering swarm around a fixed centre", HoverTrustConfig, hover_trust_loop, hover_trust_initial_state,
        tuple(HOVER_TRUST_MISSIONS),
        certifiable="two-sampler small-gain certificate at its equilibrium, local on a box (dense blocks, "
                    "interval bound of the cohesion and trust nonlinearities)")
    return {m.name: m for m in (SEARCH_AND_RESCUE, tabuada, linear, hover)}


MODELS: Mapping[str, BuiltinModel] = _registry()
