"""Self-check (not in the paper): before trusting the network on a character, test it on the
character's own earlier motion, and blend it with the two answers that need no network (numpy).

The floor of every prediction is what costs nothing: holding the last pose, and continuing every
joint at its last angular velocity (what Blender's Linear extrapolation does to each curve). On
motion unlike its training data (another studio's rig, a retargeted skeleton) the network can do
worse than either. The self-check measures that on the observed motion itself:

1. Backtests: up to CUTS earlier points e of the observed window, within CUT_SPREAD_S of the
   latest one that leaves a checked second (older motion says less about what comes next); at
   each, the network sees the frames up to e (the same context length as the real call, or what the window allows) and
   predicts up to one second (CHECK_SECONDS) of frames that were in fact observed; the two floors
   continue from e too.
2. Weights: for every horizon t (model frames after the cut) the convex weights w(t) of
   (network, linear, hold) whose blend of joint positions is closest, in the least-squares sense,
   to the observed ones (forward kinematics of the model's skeleton, relative to the root, root
   orientation included: what an animator sees). Horizons floor(t / POOL) to ceil(t * POOL) are
   pooled, so each weight rests on several horizons of every cut. Past the longest checked
   horizon the last weights are kept, Linear's share going over to the network (Check.fitted_for).
3. Trust: the least-squares weights of one clip follow its noise (a motion's past need not say
   how the network does on its future), so they are shrunk towards the network alone:
   w = (1 - s) (1, 0, 0) + s w_LS, with s a function of the horizon in seconds learnt on the
   model's training windows (experiments/fit_self_check.py): how far such weights can be trusted
   on motion with a known future. The model file's inference setting "self_check_shrink" holds
   it; SHRINK (fitted on both bundled models' training windows) serves a file without one.
4. The prediction: each joint's rotation at horizon t is the normalised weighted sum of the three
   candidates' quaternions (in one hemisphere). Root positions follow the blended root rotation.
The joints named in the model file's seam_skip (the hands and toes of 60 fps mocap: the noisiest
joints, whose last velocity and backtests say little) are left out of step 2's fit
(planning.fitted_joints); step 4 blends only the fitted joints whose rotation moves a fitted joint
(planning.blended_joints: not the wrists and feet then), the others keep the network's rotations
(docs/benchmarks/default_per_set.md).

Where the network is good the weights come out near (1, 0, 0) and change little; where it is not,
they lean to the floor that was better on this character's own motion. Nothing of the future is
used: only frames the call observed. switch: extend_motion(..., self_check=False) is plain inference.
"""
import itertools
from dataclasses import dataclass

import numpy as np

from . import rotations, skeletons

CANDIDATES = ("network", "linear", "hold")
CHECK_SECONDS = 1.0   # the longest horizon backtested
CUTS = 8              # backtest points at most (7 at 25 fps), within the latest CUT_SPREAD_S
CUT_SPREAD_S = 0.25   # the cuts lie within the latest 0.25 s that leaves room for a checked second
MIN_HORIZON = 2       # model frames: a shorter backtest says nothing, the network is used plain
POOL = 1.25           # horizons floor(t / POOL) .. ceil(t * POOL) share one weight fit
_RIDGE = 1e-9         # relative: keeps the 3x3 systems solvable when two candidates coincide
# (horizon in seconds, s), linear between the knots, held beyond them: step 3 of the docstring.
SHRINK = ((0.04, 1.0), (0.08, 1.0), (0.16, 0.65), (0.32, 0.25), (0.56, 0.3), (1, 0.55))


@dataclass
class Check:
    """What the self-check measured. weights (H, 3): per checked horizon (model frames 1..H) the
    weights of CANDIDATES; cuts: the number of backtests (0: no check, weights all network);
    context: their context length in model frames."""
    weights: np.ndarray
    cuts: int
    context: int
    fps: float = 25.0
    shrink: tuple = None  # the trust table (step 3): the model file's (Engine.self_check_shrink), else SHRINK
    blended_joints: np.ndarray = None  # indices of the joints blended (planning.blended_joints; None: all)
    linear_span: int = 1  # the Linear candidate's velocity: over this many last frame intervals

    def fitted_for(self, n):
        """(n, 3) least-squares weights (step 2) for model frames 1..n after the last observed one.
        Past the longest checked horizon H the last weights are kept, except Linear's share: a
        joint turning on at a constant speed is never a good guess for long, and nothing was
        checked there, so that share goes over to the network, linearly over the next H frames
        (no jump in the motion)."""
        if self.cuts == 0 or len(self.weights) == 0:
            return np.tile(NETWORK_ONLY, (n, 1))
        H = len(self.weights)
        t = np.arange(1, n + 1)
        w = self.weights[np.minimum(t, H) - 1].copy()
        moved = w[:, 1] * np.clip((t - H) / float(H), 0.0, 1.0)
        w[:, 0] += moved
        w[:, 1] -= moved
        return w

    def weights_for(self, n, shrink=None):
        """(n, 3) weights of CANDIDATES used for model frames 1..n (steps 2-3); shrink: another
        trust table than the check's."""
        table = shrink if shrink is not None else self.shrink if self.shrink is not None else SHRINK
        s = shrink_at(np.arange(1, n + 1) / self.fps, table)[:, None]
        return (1.0 - s) * NETWORK_ONLY + s * self.fitted_for(n)

    def summary(self, n):
        """One phrase for the report line: how far the network was trusted over the n predicted
        model frames (its mean weight over the first 0.16 s, or fewer frames, and at the last)."""
        if self.cuts == 0:
            return "self-check: too little motion observed to test the network on it, the network alone"
        w = self.weights_for(n)[:, 0]
        first = min(n, max(1, int(round(0.16 * self.fps))))
        tries = "try" if self.cuts == 1 else "tries"
        out = f"self-check on the character's own earlier motion ({self.cuts} {tries}): the first " \
              f"{first / self.fps:.2f} s {w[:first].mean():.0%} the network's"
        if w[:first].mean() < 0.995:
            out += " (the rest carries on the last motion or holds the pose)"
        if n > first:
            out += f", {w[-1]:.0%} at {n / self.fps:.2f} s"
        return out


NETWORK_ONLY = np.array([1.0, 0.0, 0.0])


def trusted(shrink):
    """Whether a trust table (None: SHRINK) lets the check change the network's answer anywhere:
    with s = 0 at every horizon the weights are the network's alone, so its backtests (and the
    extra history they read) can be skipped."""
    return shrink is None or any(float(s) > 0.0 for _, s in shrink)


def shrink_at(seconds, shrink=SHRINK):
    """s (step 3) at horizons given in seconds."""
    knots = np.asarray(shrink, dtype=np.float64)
    return np.interp(seconds, knots[:, 0], knots[:, 1])


def history_frames(n_context, fps):
    """Model frames to read for a full check: the real context, one checked second, and room for
    the cuts to spread."""
    return int(n_context + round(CHECK_SECONDS * fps) + round(CUT_SPREAD_S * fps))


def continuations(previous, last, n, span=1):
    """Quaternions (n, J, 4) of the two floors for frames 1..n after `last`: (linear, hold).
    previous, last: (J, 4) joint quaternions of the observed frame `span` frame intervals before
    the last and of the last, joint 0 the root's absolute orientation (so a turning root keeps
    turning); linear keeps their mean angular velocity (span = 1: the last two frames')."""
    t = np.arange(1, int(n) + 1, dtype=np.float64) / float(span)
    return rotations.keep_turning_at(previous, last, t), np.repeat(np.asarray(last)[None], n, axis=0)


def floors_after(observed, end, n, span=1):
    """continuations from observed frame `end` of joint quaternions observed (T, J, 4), the Linear
    candidate's velocity over `span` frame intervals (fewer where fewer frames precede `end`)."""
    span = max(1, min(int(span), int(end)))
    return continuations(observed[end - span], observed[end], n, span)


def combine(candidates, weights, progress=None):
    """candidates (3, n, J, 4) quaternions, weights (n, 3) -> (n, J, 4): the normalised weighted sum.
    Each candidate is made continuous in time and its first frame put in the network's first
    frame's hemisphere (aligning frame by frame would flip a candidate that drifts more than half
    a turn from the network, a jump in the motion: a turning root against a held one). Where the
    sum vanishes (candidates half a turn apart with the network weighted 0) the network is kept.
    progress: callable(fraction), called half-way (a long extension's blend is a tenth of its work)."""
    q = rotations.quat_continuity(np.array(candidates, dtype=np.float64), axis=1)
    if progress is not None:
        progress(0.5)
    first = np.sum(q[:, :1] * q[:1, :1], axis=-1, keepdims=True)
    q = np.where(first < 0, -q, q)
    mixed = np.einsum("cnjk,nc->njk", q, weights)
    norm = np.linalg.norm(mixed, axis=-1, keepdims=True)
    network = q[0] / np.linalg.norm(q[0], axis=-1, keepdims=True)
    return np.where(norm > 1e-6, mixed / np.maximum(norm, 1e-300), network)


def relative_positions(skeleton, quaternions):
    """(..., J, 4) absolute-root joint quaternions -> (..., J, 3) joint positions relative to the root."""
    P = skeletons.forward_kinematics(skeleton, rotations.quat_to_expmap(quaternions))
    return P - P[..., :1, :]


def simplex_least_squares(G, c):
    """argmin w'Gw - 2c'w over w >= 0, sum(w) = 1 (three variables): every active set is tried."""
    k = len(c)
    best, best_value = None, np.inf
    for s in (s for r in range(1, k + 1) for s in itertools.combinations(range(k), r)):
        s = list(s)
        m = len(s)
        K = np.zeros((m + 1, m + 1))
        K[:m, :m], K[:m, m], K[m, :m] = G[np.ix_(s, s)], 1.0, 1.0
        try:
            sol = np.linalg.solve(K, np.concatenate([c[s], [1.0]]))
        except np.linalg.LinAlgError:
            continue
        if np.any(sol[:m] < -1e-12):
            continue
        w = np.zeros(k)
        w[s] = np.maximum(sol[:m], 0.0)
        w /= w.sum()
        value = w @ G @ w - 2.0 * c @ w
        if value < best_value - 1e-15:
            best, best_value = w, value
    return best


def fit_weights(predicted, truth, progress=None):
    """predicted (3, K, H, J, 3) candidate positions, truth (K, H, J, 3) -> weights (H, 3) (module
    docstring, step 2). progress: callable(fraction of the horizons fitted)."""
    predicted, truth = np.asarray(predicted, dtype=np.float64), np.asarray(truth, dtype=np.float64)
    H = truth.shape[1]
    A = np.moveaxis(predicted, 0, -1)  # (K, H, J, 3, 3 candidates)
    G = np.einsum("khjxa,khjxb->hab", A, A)
    c = np.einsum("khjxa,khjx->ha", A, truth)
    weights = np.empty((H, 3))
    for t in range(1, H + 1):
        if progress is not None:
            progress((t - 1) / H)
        lo, hi = int(np.floor(t / POOL)), int(np.ceil(t * POOL))
        rows = slice(max(lo, 1) - 1, min(hi, H))
        Gt, ct = G[rows].sum(axis=0), c[rows].sum(axis=0)
        Gt = Gt + _RIDGE * max(np.trace(Gt), 1e-30) * np.eye(3)
        weights[t - 1] = simplex_least_squares(Gt, ct)
    return weights


def cut_ends(n_history, n_context, horizon, fps, cuts=CUTS):
    """Indices (into the observed window) of the last frame each backtest sees: up to `cuts`
    distinct frames (7 at 25 fps, whose 0.25 s is 6 frames), the latest one leaving `horizon`
    observed frames after it, the others within CUT_SPREAD_S before."""
    last = n_history - 1 - horizon
    first = max(n_context - 1, last - int(round(CUT_SPREAD_S * fps)))
    if last < first:
        return np.zeros(0, dtype=int)
    return np.unique(np.round(np.linspace(first, last, cuts)).astype(int))
