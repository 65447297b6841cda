"""Non-learned continuation for bones no model covers (fingers, props, face), in numpy.

hold:   every channel keeps its last observed value.
damped: every channel keeps moving with its last observed velocity, which decays by half every
        `half_life` seconds (so a swinging prop slows to a stop instead of drifting away).
Channels are extrapolated component by component in the bone's own rotation mode; quaternion
channels are renormalised.
"""
import numpy as np

MODES = ("keep", "hold", "damped")   # keep: leave the bone's curves alone
HALF_LIFE = 0.25                     # seconds


def extrapolate(times, values, future_times, mode, half_life=HALF_LIFE, unit_quaternion=False):
    """values (T, k) at observed times (T,), the last at times[-1] -> (F, k) at future_times."""
    values = np.asarray(values, dtype=np.float64)
    future = np.asarray(future_times, dtype=np.float64) - float(times[-1])
    last = values[-1]
    if mode == "hold" or len(values) < 2:
        out = np.repeat(last[None], len(future), axis=0)
    elif mode == "damped":
        dt = float(times[-1] - times[-2])
        velocity = (values[-1] - values[-2]) / dt
        out = last[None] + damped_time(future, half_life)[:, None] * velocity[None]
    else:
        raise ValueError(f"unknown fallback mode {mode!r} ({', '.join(MODES[1:])})")
    if unit_quaternion:
        out /= np.linalg.norm(out, axis=-1, keepdims=True)
    return out


def damped_time(t, half_life):
    """How far (in time at the initial velocity) a motion whose velocity halves every half_life has
    gone after time t: the integral of 2^(-s / half_life) from 0 to t. Bounded by half_life / ln 2."""
    k = np.log(2.0) / float(half_life)
    return (1.0 - np.exp(-k * np.asarray(t, dtype=np.float64))) / k
