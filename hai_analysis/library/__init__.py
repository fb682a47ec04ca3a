"""Library: ready models (the paper's search-and-rescue example, classical loops)."""

from ._classical import classical_etc_loop
from ._tabuada_loop import TABUADA_MISSIONS, TabuadaConfig, tabuada_initial_state, tabuada_loop
from ._registry import MODELS, BuiltinModel, parse_overrides, resolve_model
from ._search_rescue_equilibrium import commander_equilibrium
from ._search_rescue_certificate import certify_search_and_rescue, model_fingerprint
from ._search_rescue_verify import verify_search_and_rescue
from ._search_rescue import KAPPA_NAMES, mission_initial_state, search_and_rescue
from ._search_rescue_params import HORIZON, KP_VALUES, MISSIONS, TAUS, Mission, SearchRescueConfig

__all__ = ["TABUADA_MISSIONS", "TabuadaConfig", "tabuada_initial_state", "tabuada_loop", "MODELS", "BuiltinModel", "parse_overrides", "resolve_model", "HORIZON", "KAPPA_NAMES", "KP_VALUES", "MISSIONS", "TAUS", "Mission", "SearchRescueConfig", "certify_search_and_rescue", "classical_etc_loop", "commander_equilibrium", "model_fingerprint", "verify_search_and_rescue",
           "mission_initial_state", "search_and_rescue"]
