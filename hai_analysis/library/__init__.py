"""Library: ready models (the paper's search-and-rescue example, classical loops)."""

from ._classical import classical_etc_loop
from ._tabuada_loop import TABUADA_MISSIONS, TabuadaConfig, tabuada_initial_state, tabuada_loop
from ._registry import MODELS, BuiltinModel, parse_overrides, resolve_model
from ._search_rescue_equilibrium import commander_equilibrium
from ._search_rescue_certificate import certify_search_and_rescue, model_fingerprint
from ._search_rescue_problem import search_and_rescue_problem
from ._certify_builtin import builtin_problem, model_record, rebuild, verify_builtin
from ._linear_hai import LINEAR_HAI_MISSIONS, LinearHAIConfig, linear_hai_equilibrium, linear_hai_initial_state, linear_hai_loop
from ._hover_trust import HOVER_TRUST_MISSIONS, HoverTrustConfig, hover_trust_equilibrium, hover_trust_initial_state, hover_trust_loop
from ._search_rescue_verify import verify_search_and_rescue
from ._search_rescue import KAPPA_NAMES, mission_initial_state, search_and_rescue
from ._search_rescue_params import HORIZON, KP_VALUES, MISSIONS, TAUS, Mission, SearchRescueConfig

__all__ = ["search_and_rescue_problem", "builtin_problem", "model_record", "rebuild", "verify_builtin",
           "LINEAR_HAI_MISSIONS", "LinearHAIConfig", "linear_hai_equilibrium", "linear_hai_initial_state", "linear_hai_loop",
           "HOVER_TRUST_MISSIONS", "HoverTrustConfig", "hover_trust_equilibrium", "hover_trust_initial_state", "hover_trust_loop",
           "TABUADA_MISSIONS", "TabuadaConfig", "tabuada_initial_state", "tabuada_loop", "MODELS", "BuiltinModel", "parse_overrides", "resolve_model", "HORIZON", "KAPPA_NAMES", "KP_VALUES", "MISSIONS", "TAUS", "Mission", "SearchRescueConfig", "certify_search_and_rescue", "classical_etc_loop", "commander_equilibrium", "model_fingerprint", "verify_search_and_rescue",
           "mission_initial_state", "search_and_rescue"]
