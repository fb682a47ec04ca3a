"""examples/own_model: a model from the public API only goes through every step (simulate .. validate)."""

import runpy
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "own_model" / "own_model.py"


def test_own_model_is_certified_verified_and_validated(capsys):
    module = runpy.run_path(str(EXAMPLE), run_name="own_model_example")
    module["main"](3)
    out = capsys.readouterr().out
    assert "simulate: END_OF_HORIZON" in out
    assert "0 basic-condition failures" in out
    assert "certify: own_model: certified" in out and "reduction dense" in out
    assert "verify: accepted" in out
    assert "validate: validation on 3 arcs" in out and "PASSED" in out
