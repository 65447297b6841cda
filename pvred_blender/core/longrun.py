"""Long extensions (numpy): past the horizon the network was measured at, the motion eases into a
fallback the report names, instead of the network's own long-run drift (a walk extended by 30 s
raised its arms sideways by 13 s and flailed them above the head by 30 s).

NETWORK_SECONDS: the longest horizon the benchmarks measure the networks at (BENCHMARKS.md:
80-1000 ms); from there the joints ease over EASE_SECONDS into
- a loop of the observed motion's last cycle, where the observed motion repeats (a walk, a run):
  the mismatch m(P) of the body-frame joint positions of the last P frames to those P frames
  earlier rises with the lag P from nothing to a peak (half a cycle) and falls again at the
  period: P is the lag of least mismatch after the first peak (of at least half the largest
  mismatch), in MIN_PERIOD..MAX_PERIOD seconds and short of the longest lag looked at, accepted
  where m(P) is at most CYCLE_MATCH of the peak's. The loop's phase is the one whose pose is
  closest to the network's at NETWORK_SECONDS, and its heading is turned to the network's there;
  each pass of the loop turns on by the heading change the observed cycle made (a walk on a curve
  keeps curving, a straight one stays straight);
- else holding the pose the network reached at NETWORK_SECONDS, the root slowing to a stop.
Past NETWORK_SECONDS no joint turns further from its rest than it was seen to (in the observed
window, the fallback, or the network's pose at NETWORK_SECONDS).
The root's ground speed is the observed one (rootmotion.continue_root) along the eased headings.
Extensions no longer than NETWORK_SECONDS, or so little longer that the fallback would weigh less
than MIN_WEIGHT at their last key (up to about 1.13 s), are not changed.
"""
from dataclasses import dataclass

import numpy as np

from . import rootmotion, rotations, skeletons, timing

NETWORK_SECONDS = 1.0
EASE_SECONDS = 1.0
MIN_PERIOD, MAX_PERIOD = 0.4, 1.6   # seconds: the gait cycles of walks and runs
CYCLE_MATCH = 0.5                    # a cycle's mismatch to the one before, over the half cycle's
HISTORY_SECONDS = 2 * MAX_PERIOD + 0.2  # observed motion read for a long extension (two cycles)
MIN_WEIGHT = 0.05  # the fallback's least weight at an extension's last key for it to be used


@dataclass
class Fallback:
    """What a long extension eased into: kind "loop" (period: model frames) or "hold", from model
    frame `start` (after the last observed one) over `ease` frames."""
    kind: str
    start: int
    ease: int
    period: int = 0

    def phrase(self, fps):
        """The report's words for it."""
        after = f"past {self.start / fps:.1f} s"
        if self.kind == "loop":
            return f"{after} the motion eases into a loop of the action's last {self.period / fps:.2f} s (it repeats)"
        return f"{after} the motion eases into holding the pose (the observed motion does not repeat)"


def needs_fallback(n_model, fps):
    """Whether an extension of n_model model frames (planning.model_frames_needed's, one past the
    last key) reaches far enough past NETWORK_SECONDS for the fallback to weigh MIN_WEIGHT at its
    last key (a shorter one is left as the network made it, and reads no extra history)."""
    start, ease = int(round(NETWORK_SECONDS * fps)), int(round(EASE_SECONDS * fps))
    return float(_ease(n_model - 1, start, ease)) >= MIN_WEIGHT


def _body_frame(expmaps):
    """The joints' exp maps with the root's rotation taken out: poses compared as the body moves."""
    out = np.array(expmaps, dtype=np.float64, copy=True)
    out[..., 0, :] = 0.0
    return out


def find_period(skeleton, expmaps, fps):
    """The observed motion's cycle in model frames, or None where it does not repeat (module
    docstring). expmaps: (T, J, 3) observed joint exp maps, joint 0 the absolute root orientation."""
    positions = skeletons.forward_kinematics(skeleton, _body_frame(expmaps))
    positions = positions - positions[:, :1]
    T = len(positions)
    hi = min(int(round(MAX_PERIOD * fps)), T // 2)
    lags = np.arange(1, hi + 1)
    if hi < int(round(MIN_PERIOD * fps)):
        return None
    mismatch = np.array([np.linalg.norm(positions[T - p:] - positions[T - 2 * p:T - p], axis=-1).mean() for p in lags])
    # the first peak that is a real one (at least half the largest mismatch: not a bump of noise)
    rising = np.flatnonzero((mismatch[1:-1] >= mismatch[:-2]) & (mismatch[1:-1] > mismatch[2:])
                            & (mismatch[1:-1] >= 0.5 * mismatch.max()))
    if len(rising) == 0 or mismatch[rising[0] + 1] < 1e-9:
        return None  # no peak: still, or no lag long enough to come round again
    peak = rising[0] + 1
    after = np.flatnonzero((lags > lags[peak]) & (lags >= MIN_PERIOD * fps))
    if len(after) == 0:
        return None
    best = after[int(np.argmin(mismatch[after]))]
    if best == len(lags) - 1:
        return None  # still falling at the longest lag looked at: no trough, no cycle seen
    return int(lags[best]) if mismatch[best] <= CYCLE_MATCH * mismatch[peak] else None


def _wrapped(angle):
    """An angle in (-pi, pi]."""
    return float(np.angle(np.exp(1j * angle)))


def _ease(k, start, ease):
    """The fallback's weight at model frame k: eased in over `ease` frames from `start`."""
    return timing.smoothstep((np.asarray(k, dtype=np.float64) - start) / max(ease, 1))


def cycle_loop(skeleton, observed, network, start, period):
    """(n, J, 3) exp maps of the observed last cycle looped from frame `start` on (model frames
    after the last observed one, 1-based), in the phase closest to the network's pose there,
    its heading turned to the network's and turning on by the cycle's own change per pass."""
    cycle = observed[-period:]
    target = skeletons.forward_kinematics(skeleton, _body_frame(network[start - 1:start]))
    cycle_pos = skeletons.forward_kinematics(skeleton, _body_frame(cycle))
    phase = int(np.argmin(np.linalg.norm((cycle_pos - cycle_pos[:, :1]) - (target - target[:, :1]), axis=-1)
                          .mean(axis=-1)))
    G_cycle = rotations.expmap_to_rotmat(cycle[:, 0])
    headings = rootmotion.heading(G_cycle)
    ends = rootmotion.heading(rotations.expmap_to_rotmat(observed[[-period - 1, -1], 0]))
    per_pass = _wrapped(ends[1] - ends[0])
    offset = _wrapped(rootmotion.heading(rotations.expmap_to_rotmat(network[start - 1, 0])) - headings[phase])
    n = len(network)
    k = np.arange(1, n + 1)
    steps = phase + (k - start)  # cycle frames since the loop's first, from its phase
    index = np.mod(steps, period)
    passes = np.floor_divide(steps, period)
    out = cycle[index].copy()
    turn = offset + passes * per_pass
    out[:, 0] = rotations.rotmat_to_expmap(G_cycle[index] @ rootmotion.yaw_matrix(-turn))
    return out


def settle(skeleton, observed, network, fps):
    """(exp maps (n, J, 3) as keyed, the Fallback or None, the root's speed factor per frame (n,))
    for the network's n predicted frames after the observed (T, J, 3) ones."""
    network = np.asarray(network, dtype=np.float64)
    n = len(network)
    start = int(round(NETWORK_SECONDS * fps))
    if not needs_fallback(n, fps):
        return network, None, np.ones(n)
    ease = int(round(EASE_SECONDS * fps))
    period = find_period(skeleton, observed, fps)
    w = _ease(np.arange(1, n + 1), start, ease)
    if period is not None:
        target, speed = cycle_loop(skeleton, np.asarray(observed, dtype=np.float64), network, start, period), np.ones(n)
        fallback = Fallback("loop", start, ease, period)
    else:
        target, speed = np.repeat(network[start - 1:start], n, axis=0), 1.0 - w
        fallback = Fallback("hold", start, ease)
    q_net, q_to = rotations.expmap_to_quat(network), rotations.expmap_to_quat(target)
    q_to = rotations.in_hemisphere_of(q_to, q_net)
    blended = rotations.nlerp(q_net, q_to, w[:, None])
    # past the horizon no joint turns further from its rest than it was seen to: in the observed
    # window, in the fallback, or in the network's pose at the horizon (the network's drift
    # during the ease could otherwise bend an elbow past anything observed)
    seen = np.concatenate([np.asarray(observed)[:, 1:], target[:, 1:], network[start - 1:start, 1:]])
    blended[start:, 1:] = _capped(blended[start:, 1:], rotation_angles(seen).max(axis=0))
    return rotations.quat_to_expmap(rotations.quat_continuity(blended, axis=0)), fallback, speed


def rotation_angles(expmaps):
    """The angle (0..pi) of each rotation given as exp maps (..., 3): how far it turns from rest."""
    return np.linalg.norm(rotations.quat_to_expmap(rotations.expmap_to_quat(expmaps)), axis=-1)


def _capped(q, limit):
    """Unit quaternions (..., J, 4) whose angle exceeds limit (J,) turned back to it about their axis."""
    angle = np.linalg.norm(rotations.quat_to_expmap(q), axis=-1)
    return rotations.quat_power(q, np.minimum(1.0, limit / np.maximum(angle, 1e-12)))
