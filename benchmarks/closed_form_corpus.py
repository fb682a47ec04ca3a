"""Closed-form certificates on the seeded linear corpus: how many are certified and verified, median tau*/exact.

Run:  python benchmarks/closed_form_corpus.py [--n 50] [--seed 20240601]   (about 2 minutes on 2 cores)
"""

from __future__ import annotations

import argparse

import numpy as np

from hai_analysis.certify import certify_linear, exact_periodic_limit, linear_corpus, verify


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--seed", type=int, default=20240601)
    args = ap.parse_args()
    loops = list(linear_corpus(args.n, seed=args.seed))
    ok = verified = above = 0
    ratios = []
    for loop in loops:
        cert, exact = certify_linear(loop, "closed-form"), exact_periodic_limit(loop)
        if cert.certified:
            ok += 1
            verified += verify(cert, loop).accepted
            above += cert.tau_star > exact
        ratios.append(cert.tau_star / exact if cert.certified else 0.0)
    print(f"closed form: certified {ok}/{len(loops)}, verified {verified}, above exact {above}, "
          f"median tau*/exact {np.median(ratios):.3f}, min {np.min(ratios):.3f}")


if __name__ == "__main__":
    main()
