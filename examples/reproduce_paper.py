"""Reproduce the paper's numerical example (§IV): report, ``report.json`` and Figs. 2–7.

Usage::

    python examples/reproduce_paper.py --out out/paper

Simulates the three missions of Table I for ``tau = 0.1, 1, 20`` (and the
``k_p = 40`` run of ``M^A_1``, and the alternative readings), prints the
report side by side with the paper's numbers, and writes ``report.json``
and the figures into ``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hai_analysis.reporting import make_figures, paper_report, run_paper_missions

#: Default output folder.
DEFAULT_OUT = Path("out/paper")
#: Name of the JSON report written into the output folder.
REPORT_FILE = "report.json"


def main(argv: list[str] | None = None) -> int:
    """Run everything and write the outputs; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    runs = run_paper_missions()
    report = paper_report(runs)
    print(report)
    paths = [report.save_json(args.out / REPORT_FILE)]
    paths += make_figures(runs, args.out)
    print("\nwrote:")
    for p in paths:
        print(f"  {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
