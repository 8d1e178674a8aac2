"""Resampling 10^6 particles: locmap against filterpy.monte_carlo in the same run.

Run: python benchmarks/bench_resampling.py [--particles N] [--repeat R]

Prints the best-of-R time of each resampler and the speed ratio filterpy / locmap (goal for systematic
resampling: at least 10). filterpy draws from numpy's global generator, locmap from an explicit Generator.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np
from filterpy import monte_carlo as fp

from locmap.estimation import particles as lp

PAIRS = [
    ("systematic", lp.systematic, fp.systematic_resample),
    ("stratified", lp.stratified, fp.stratified_resample),
    ("multinomial", lp.multinomial, fp.multinomial_resample),
    ("residual", lp.residual, fp.residual_resample),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=10**6)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    np.random.seed(0)
    w = rng.random(args.particles) ** 4
    w /= w.sum()
    print(f"{args.particles} particles, best of {args.repeat}")
    print(f"{'method':<12} {'locmap [ms]':>12} {'filterpy [ms]':>14} {'ratio':>8}")
    ratios = {}
    for name, ours, theirs in PAIRS:
        t_ours = min(timeit.repeat(lambda f=ours: f(w, rng), number=1, repeat=args.repeat))
        t_theirs = min(timeit.repeat(lambda f=theirs: f(w), number=1, repeat=args.repeat))
        ratios[name] = t_theirs / t_ours
        print(f"{name:<12} {1e3 * t_ours:12.2f} {1e3 * t_theirs:14.2f} {ratios[name]:8.1f}")
    ratio = ratios["systematic"]
    verdict = "met" if ratio >= 10 else "MISSED"
    print(f"systematic speed ratio filterpy/locmap: {ratio:.1f} (goal >= 10): {verdict}")


if __name__ == "__main__":
    main()
