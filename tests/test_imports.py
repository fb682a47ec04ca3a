"""Building and simulating a model never imports the SDP stack (issue 9: lazy imports).

Each test runs a fresh interpreter (what a user's script or the command line starts from) and
prints which of the heavy modules it imported; there is no timing assertion (the measured
import times are in benchmarks/README.md).
"""

import subprocess
import sys

#: Modules of the SDP stack that certification needs and simulation must not import.
SDP_STACK = ("cvxpy", "clarabel")

CODE = """
import sys
from hai_analysis.library import MODELS, mission_initial_state, search_and_rescue
from hai_analysis.simulate import simulate
loop = search_and_rescue()
simulate(loop.hybrid, mission_initial_state(loop, "A"), (0.0, 0.5))
import hai_analysis.cli
print("cvxpy" in sys.modules, "clarabel" in sys.modules)
"""

#: Import the simulator first, then build a small built-in model and simulate it, alone and batched.
SIMULATE_FIRST = """
import sys
import hai_analysis.simulate as hs
after_import = sorted(m for m in {stack} if m in sys.modules)
from hai_analysis.library import MODELS
spec = MODELS["tabuada2007"]
loop = spec.build()
z0 = spec.initial_state(loop, spec.missions[0], loop.param_values())
one = hs.simulate(loop.hybrid, z0, (0.0, 2.0))
two = hs.simulate_batch(loop.hybrid, [z0, 2 * z0], (0.0, 2.0), threads=1)
assert one.success and one.n_jumps > 0 and all(t.success for t in two)
print(after_import, sorted(m for m in {stack} if m in sys.modules), "hai_analysis.certify" in sys.modules)
"""

#: ``hai-analysis simulate`` of a built-in model, in this interpreter (click's standalone mode off).
CLI_SIMULATE = """
import sys
from hai_analysis.cli import main
main(["simulate", "--model", "tabuada2007", "--horizon", "1", "--no-figures", "--out", sys.argv[1], "--json"],
     standalone_mode=False)
print(sorted(m for m in {stack} if m in sys.modules), file=sys.stderr)
"""


def _run(code: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code.format(stack=SDP_STACK), *args], capture_output=True,
                          text=True, check=True)


def test_simulating_does_not_import_cvxpy():
    out = _run(CODE).stdout.split()
    assert out == ["False", "False"]


def test_importing_the_simulator_and_simulating_a_small_model_does_not_import_cvxpy():
    out = _run(SIMULATE_FIRST).stdout.strip()
    assert out == "[] [] False", out


def test_the_simulate_command_does_not_import_cvxpy(tmp_path):
    res = _run(CLI_SIMULATE, str(tmp_path / "out"))
    assert res.stderr.strip().splitlines()[-1] == "[]", res.stderr
    assert (tmp_path / "out" / "summary.json").is_file()
