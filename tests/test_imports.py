"""Building and simulating a model never imports the SDP stack (issue 9: lazy imports)."""

import subprocess
import sys

CODE = """
import sys
from hai_analysis.library import MODELS, mission_initial_state, search_and_rescue
from hai_analysis.simulate import simulate
loop = search_and_rescue()
simulate(loop.hybrid, mission_initial_state(loop, "A"), (0.0, 0.5))
import hai_analysis.cli
print("cvxpy" in sys.modules, "clarabel" in sys.modules)
"""


def test_simulating_does_not_import_cvxpy():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]
