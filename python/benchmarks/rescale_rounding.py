"""How far Gymnasium's ``RescaleAction`` lands past a stiffness box's bounds: the measurement
behind v0's slack (python/src/lib.rs, ``slack_ulps``: four float32 ulps of the range's
larger bound).

    python python/benchmarks/rescale_rounding.py [--ranges 3000] [--seed 1]

For the default range [0.1, 4] and ``--ranges`` random ones [lo, hi] (lo in [0.01, 5],
hi − lo in [0.1, 50]), v0's float32 box (bounds rounded inward, as ``PegInHoleEnv``
declares it) is rescaled by Gymnasium's own ``rescale_box`` (what ``RescaleAction``
applies) onto each wrapper interval, and the wrapper's bounds, in float32 and in float64,
are mapped back. Prints, per interval, the largest distance past [lo, hi] in float32 ulps
of max(|lo|, |hi|). Needs only NumPy and Gymnasium, not pegrl.
"""

import argparse

import gymnasium
import numpy as np
from gymnasium.spaces import Box
from gymnasium.wrappers.utils import rescale_box

INTERVALS = [(-1, 1), (0, 1), (-2, 2), (-10, 10), (-100, 100), (-1000, 1000), (-5, -4.9)]


def inward(lo, hi):
    """float32 bounds within [lo, hi], as PegInHoleEnv rounds v0's box."""
    low, high = np.float32(lo), np.float32(hi)
    if float(low) < lo:
        low = np.nextafter(low, np.float32(np.inf))
    if float(high) > hi:
        high = np.nextafter(high, np.float32(-np.inf))
    return low, high


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ranges", type=int, default=3000)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    rng = np.random.default_rng(args.seed)
    ranges = [(0.1, 4.0)] + [(lo, lo + float(rng.uniform(0.1, 50))) for lo in rng.uniform(0.01, 5, args.ranges)]
    default = {interval: past_bounds(*ranges[0], interval) for interval in INTERVALS}
    worst = {interval: max(past_bounds(lo, hi, interval) for lo, hi in ranges) for interval in INTERVALS}
    print(f"{args.ranges} random stiffness ranges (seed {args.seed}) and the default [0.1, 4]; "
          f"gymnasium {gymnasium.__version__}, numpy {np.__version__}")
    print()
    print("| RescaleAction onto | past a bound, default [0.1, 4] | past a bound, worst range |")
    print("| --- | --- | --- |")
    for interval in INTERVALS:
        print(f"| [{interval[0]}, {interval[1]}] | {default[interval]:.2f} | {worst[interval]:.2f} |")
    print("(float32 ulps of the range's larger bound; the wrapper's bounds in float32 and float64)")


def past_bounds(lo, hi, interval):
    """How far RescaleAction onto `interval` maps its bounds past [lo, hi], in float32 ulps
    of max(|lo|, |hi|): the larger over float32 and float64 actions."""
    low, high = inward(lo, hi)
    box = Box(np.full(3, low), np.full(3, high), dtype=np.float32)
    ulp = float(np.spacing(np.float32(max(abs(lo), abs(hi)))))
    space, _, backward = rescale_box(box, np.float32(interval[0]), np.float32(interval[1]))
    past = 0.0
    for dtype in (np.float32, np.float64):
        y_low = float(backward(space.low.astype(dtype))[0])
        y_high = float(backward(space.high.astype(dtype))[0])
        past = max(past, lo - y_low, y_high - hi)
    return past / ulp


if __name__ == "__main__":
    main()
