"""Library: ready models (the paper's search-and-rescue example, classical loops)."""

from ._classical import classical_etc_loop
from ._registry import MODELS, BuiltinModel, parse_overrides, resolve_model
from ._search_rescue import KAPPA_NAMES, mission_initial_state, search_and_rescue
from ._search_rescue_params import HORIZON, KP_VALUES, MISSIONS, TAUS, Mission, SearchRescueConfig

__all__ = ["MODELS", "BuiltinModel", "parse_overrides", "resolve_model", "HORIZON", "KAPPA_NAMES", "KP_VALUES", "MISSIONS", "TAUS", "Mission", "SearchRescueConfig", "classical_etc_loop",
           "mission_initial_state", "search_and_rescue"]
