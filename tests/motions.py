"""Motions and poses of the paper's Delta that tests share."""

from deltarod.core import trajectories
from deltarod.core.trajectories import Trajectory


def long_gate(seconds: float) -> Trajectory:
    """The gate back and forth for ``seconds`` (a multiple of 0.6 s), 1 kHz: 1000 * seconds + 1 samples."""
    base = trajectories.STANDARD_WAYPOINTS["gate"]
    pts, durs = [base[0]], []
    for r in range(round(seconds / 0.6)):
        pts += list(base[1:] if r % 2 == 0 else tuple(reversed(base))[1:])
        durs += [0.1, 0.4, 0.1]
    return trajectories.from_segments("long gate", pts, durs)


#: A reachable pose of the paper's robot whose leg 3 is within about 1e-8 (relative) of singular (its upper arm
#: nearly in line with its bars): a platform moving at 0.37 m/s there would turn motor 3 at 5.6e7 rad/s. Found by
#: a user's audit, where the reference wrote torques of 7e21 N·m and the paper model failed without naming why.
SINGULAR_POSE = (-0.8435973700660778, 0.30257282457873197, -0.20427594043000252)
#: The motion given there: velocity m/s, acceleration m/s².
SINGULAR_V = (0.3, 0.2, 0.1)
SINGULAR_A = (1.0, 2.0, 3.0)
