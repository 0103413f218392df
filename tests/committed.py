"""Comparing a committed generated file with what the code generates now, to round-off.

A generated file's numbers come from numpy's vectorized trigonometry (the five-bar's home angles, the Delta's
placements), whose last bits depend on the processor's SIMD kernels (AVX-512 on one machine, AVX2 on another): the
same code writes 1.5499614861262483 on one and 1.5499614861262487 on the other. So a committed file is current when
its text is the fresh one's with every number within a relative 1e-12 (a change of the generator moves far more)."""

from __future__ import annotations

import re

import numpy as np

#: A decimal number as the generators write them (Python's repr or %.17g).
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
#: Relative and absolute tolerance of a committed number.
RTOL, ATOL = 1e-12, 1e-15


def same_to_round_off(committed: str, fresh: str) -> str | None:
    """None where the two texts are the same but for their numbers' round-off; else what differs (one line)."""
    skeleton_a, skeleton_b = NUMBER.sub("#", committed), NUMBER.sub("#", fresh)
    if skeleton_a != skeleton_b:
        for k, (la, lb) in enumerate(zip(skeleton_a.splitlines(), skeleton_b.splitlines()), start=1):
            if la != lb:
                return f"line {k}: {la.strip()[:80]!r} is now {lb.strip()[:80]!r}"
        return "the files have different lengths"
    a = np.array([float(x) for x in NUMBER.findall(committed)])
    b = np.array([float(x) for x in NUMBER.findall(fresh)])
    off = ~np.isclose(a, b, rtol=RTOL, atol=ATOL)
    if off.any():
        k = int(np.argmax(off))
        return f"number {k + 1}: {float(a[k])!r} is now {float(b[k])!r}"
    return None
