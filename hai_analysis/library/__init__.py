"""Library: ready models (the paper's search-and-rescue example, the classical loop, two more HAI loops),
their registered hooks and certification problems.

The certificate-related names are imported on first use (PEP 562), so that building and simulating a
model never imports the SDP stack (cvxpy, Clarabel).
"""

from importlib import import_module

from ._classical import classical_etc_loop
from ._hover_trust import (HOVER_TRUST_MISSIONS, HoverTrustConfig, hover_trust_equilibrium, hover_trust_initial_state,
                           hover_trust_loop)
from ._linear_hai import (LINEAR_HAI_MISSIONS, LinearHAIConfig, linear_hai_equilibrium, linear_hai_initial_state,
                          linear_hai_loop)
from ._registry import MODELS, BuiltinModel, parse_overrides, resolve_model
from ._search_rescue import KAPPA_NAMES, mission_initial_state, search_and_rescue
from ._search_rescue_equilibrium import commander_equilibrium
from ._search_rescue_params import HORIZON, KP_VALUES, MISSIONS, TAUS, Mission, SearchRescueConfig
from ._tabuada_loop import TABUADA_MISSIONS, TabuadaConfig, tabuada_initial_state, tabuada_loop

#: Names that need the certificate engine, and the module that defines each.
_LAZY = {
    "certify_search_and_rescue": "._search_rescue_certificate", "model_fingerprint": "._search_rescue_certificate",
    "search_and_rescue_problem": "._search_rescue_problem", "verify_search_and_rescue": "._search_rescue_verify",
    "builtin_problem": "._certify_builtin", "model_record": "._certify_builtin", "rebuild": "._certify_builtin",
    "verify_builtin": "._certify_builtin",
}
from ._file_models import is_model_file
from ._export import export_model
from ._search_rescue_params import CONVERGENCE_TOL


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["search_and_rescue_problem", "builtin_problem", "model_record", "rebuild", "verify_builtin",
           "LINEAR_HAI_MISSIONS", "LinearHAIConfig", "linear_hai_equilibrium", "linear_hai_initial_state",
           "linear_hai_loop", "HOVER_TRUST_MISSIONS", "HoverTrustConfig", "hover_trust_equilibrium",
           "hover_trust_initial_state", "hover_trust_loop", "TABUADA_MISSIONS", "TabuadaConfig",
           "tabuada_initial_state", "tabuada_loop", "MODELS", "BuiltinModel", "parse_overrides", "resolve_model",
           "HORIZON", "KAPPA_NAMES", "KP_VALUES", "MISSIONS", "TAUS", "Mission", "SearchRescueConfig",
           "certify_search_and_rescue", "classical_etc_loop", "commander_equilibrium", "model_fingerprint",
           "verify_search_and_rescue", "mission_initial_state", "search_and_rescue", "is_model_file", "export_model", "CONVERGENCE_TOL",
]
