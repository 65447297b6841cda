"""numpy inference for PVRED model files: the same equations as model/network.py, no torch.

Used by the Blender extension; tested against the PyTorch model in eval mode to 1e-5.
"""
import numpy as np

from . import blas, mirror, modelfile, seam
from .errors import PVREDError
from .modelfile import ModelFile, load_model


def position_embedding(timestamps, dim):
    """Eq. 7: p_t(2i) = sin(t / 10000^(2i/d)), p_t(2i-1) = cos(t / 10000^(2i/d)), 1 <= i <= ceil(d/2).

    Dimensions are 1-based in the paper: 0-based column 2i-2 holds the cosine, 2i-1 the sine.
    Returns (len(timestamps), dim) float64. The only definition; the trainer uses it too.
    """
    t = np.asarray(timestamps, dtype=np.float64)[:, None]
    i = np.arange(1, (dim + 1) // 2 + 1, dtype=np.float64)
    angle = t / np.power(10000.0, 2.0 * i / dim)
    table = np.stack([np.cos(angle), np.sin(angle)], axis=-1).reshape(len(t), -1)
    return table[:, :dim]


def fill_predicted_columns(observed, predicted, columns):
    """Dataset-layout frames (..., n_future, all columns) from a model's prediction of some columns.

    observed: (..., M, all columns) frames; predicted: (..., n_future, len(columns)). The columns the
    model does not produce (the root position) repeat the last observed frame. Float64. The only
    definition: the engine and the PyTorch trainer's validation (model/export.py) both use it.
    """
    n_future = np.shape(predicted)[-2]
    out = np.repeat(np.asarray(observed, dtype=np.float64)[..., -1:, :], n_future, axis=-2)
    out[..., columns] = predicted
    return out


def _sigmoid(x):
    return 0.5 * (1.0 + np.tanh(0.5 * x))  # no overflow warnings for large |x|


class Engine:
    """Predicts future pose vectors from observed ones with a loaded model file."""

    def __init__(self, model, dtype=np.float32, mirror_average=None, seam_frames=None, seam_skip=None):
        """model: a ModelFile or a path. dtype: float32 (fast, as trained) or float64.
        mirror_average: predict_clip averages the prediction with the mirrored prediction of the
        mirrored clip (see predict_clip); seam_frames: predict_clip turns its first frames towards
        the observed velocity (core/seam.py; 0 = off), seam_skip: except on these joints (names; the
        self-check leaves them out of its fit too, planning.fitted_joints);
        None = as the model file's "inference" settings say."""
        if not isinstance(model, ModelFile):
            model = load_model(model)
        self.model = model
        self.dtype = np.dtype(dtype)
        meta, w = model.meta, model.weights
        if mirror_average is None:
            mirror_average = bool(meta.get("inference", {}).get("mirror_average", False))
        self.mirror_average = bool(mirror_average)
        if seam_frames is None:
            seam_frames = meta.get("inference", {}).get("seam_frames", 0)
        if isinstance(seam_frames, bool) or not isinstance(seam_frames, (int, float)) or \
                not 0 <= seam_frames <= modelfile.MAX_SEAM_FRAMES:
            raise PVREDError(f"seam_frames must be a number from 0 to {modelfile.MAX_SEAM_FRAMES}, got {seam_frames!r}")
        self.seam_frames = float(seam_frames)
        if seam_skip is None:
            seam_skip = meta.get("inference", {}).get("seam_skip", ())
        problem = modelfile.seam_skip_problem(seam_skip, model.skeleton)
        if problem:
            raise PVREDError(problem)
        self.seam_skip = tuple(seam_skip)
        # the self-check's trust table (core/selfcheck.py; None: its default), validated by the loader
        shrink = meta.get("inference", {}).get("self_check_shrink")
        self.self_check_shrink = None if shrink is None else tuple(tuple(float(x) for x in k) for k in shrink)
        # the check's Linear candidate continues the velocity over this many last frames (validated by the loader)
        self.self_check_linear_frames = int(meta.get("inference", {}).get("self_check_linear_frames", 1))
        # raises, naming the skeleton, when its left and right sides do not mirror
        self._mirror_perm = mirror.mirror_permutation(model.skeleton) if self.mirror_average else None
        self.pose_dim = int(meta["pose_dim"])
        self.hidden_size = int(meta["hidden_size"])
        self.observed_length = int(meta["observed_length"])
        self.use_velocity = bool(meta["switches"]["velocity"])
        self.use_position = bool(meta["switches"]["position"])
        self.input_columns = np.asarray(meta["input_columns"], dtype=int)
        self.output_columns = np.asarray(meta["output_columns"], dtype=int)
        # Stored as (out, in) like torch; transposed once so each step is a row-vector product.
        def transposed(name):
            return np.ascontiguousarray(w[name].T, dtype=self.dtype)

        self.U = transposed("cell.input_weights.weight")
        self.b = w["cell.input_weights.bias"].astype(self.dtype)
        self.W_zr = transposed("cell.gate_weights.weight")
        self.W_h = transposed("cell.candidate_weights.weight")
        self.W_out = transposed("velocity_out.weight")
        self.b_out = w["velocity_out.bias"].astype(self.dtype)
        self.active_mask = w["active_mask"].astype(self.dtype)

    def _step_inputs(self, x, v, p):
        parts = [x]
        if self.use_velocity:
            parts.append(v)
        if self.use_position:
            parts.append(np.broadcast_to(p, x.shape[:-1] + p.shape[-1:]))
        return np.concatenate(parts, axis=-1)

    def _gru(self, projected, h):
        H = self.hidden_size
        zr = _sigmoid(projected[..., :2 * H] + h @ self.W_zr)
        z, r = zr[..., :H], zr[..., H:]
        candidate = np.tanh(projected[..., 2 * H:] + (r * h) @ self.W_h)
        return (1.0 - z) * h + z * candidate

    def predict(self, observed, n_future, progress=None):
        """observed: (M, D) or (B, M, D) pose vectors (M >= 2); returns (n_future, D) or (B, n_future,
        D). progress: callable(fraction of the predicted frames done), every 5% of them."""
        observed = np.asarray(observed, dtype=self.dtype)
        single = observed.ndim == 2
        if single:
            observed = observed[None]
        if observed.ndim != 3 or observed.shape[-1] != self.pose_dim:
            raise PVREDError(f"observed poses have shape {observed.shape}, expected (frames, {self.pose_dim})")
        B, n, D = observed.shape
        if n < 2:
            raise PVREDError(f"{n} observed frame(s): the model needs at least 2 (it uses velocities)")
        if int(n_future) < 1:
            raise PVREDError(f"frames to predict must be at least 1, got {n_future}")
        if not np.all(np.isfinite(observed)):
            raise PVREDError("observed poses contain NaN or infinite values")
        if B <= 8:  # small products: BLAS threads cost more than they give (blas.py)
            with blas.single_threaded():
                return self._run(observed, n_future, single, progress)
        return self._run(observed, n_future, single, progress)

    def _run(self, observed, n_future, single, progress=None):
        B, n, D = observed.shape
        first = self.observed_length - n + 1
        pos = position_embedding(np.arange(first, first + n + n_future), D).astype(self.dtype)
        velocity = np.concatenate([np.zeros_like(observed[:, :1]), np.diff(observed, axis=1)], axis=1)
        h = np.zeros((B, self.hidden_size), dtype=self.dtype)
        projected = self._step_inputs(observed[:, :-1], velocity[:, :-1], pos[:n - 1]) @ self.U + self.b
        for t in range(n - 1):
            h = self._gru(projected[:, t], h)
        x, v = observed[:, -1], velocity[:, -1]
        out = np.empty((B, n_future, D), dtype=self.dtype)
        every = max(1, n_future // 20)
        for k in range(n_future):
            if progress is not None and k % every == 0:
                progress(k / n_future)
            h = self._gru(self._step_inputs(x, v, pos[n - 1 + k]) @ self.U + self.b, h)
            v = (h @ self.W_out + self.b_out) * self.active_mask
            x = x + v
            out[:, k] = x
        return out[0] if single else out

    def predict_clip(self, frames, n_future, progress=None):
        """Dataset-layout frames (M, columns) or (B, M, columns) -> the next n_future frames in
        the same layout. Columns the model does not produce (the root position) repeat the last
        observed frame. With mirror_average, the mean of two predictions (below)."""
        frames = np.asarray(frames, dtype=np.float64)
        n_cols = self.model.skeleton.n_columns
        if frames.ndim not in (2, 3) or frames.shape[-1] != n_cols:
            raise PVREDError(f"clip has shape {frames.shape}, expected (frames, {n_cols}) "
                             f"for skeleton {self.model.skeleton.name}")
        if not self.mirror_average:
            return seam.blend(frames, self._predict_clip(frames, n_future, progress), self.model.skeleton,
                              self.seam_frames, self.seam_skip)
        # mirror averaging (not in the paper): the clip and its mirror image run as one batch; the
        # mirror image's prediction, mirrored back, is averaged with the clip's, joint by joint.
        # Two views of one motion average out part of each one's drift at long horizons.
        skel, perm = self.model.skeleton, self._mirror_perm
        stacked = np.stack([frames, mirror.mirror_frames(skel, frames, perm)])
        both = self._predict_clip(stacked.reshape((-1,) + frames.shape[-2:]), n_future, progress)
        both = both.reshape((2,) + frames.shape[:-2] + both.shape[-2:])
        averaged = mirror.average_frames(both[0], mirror.mirror_frames(skel, both[1], perm))
        return seam.blend(frames, averaged, skel, self.seam_frames, self.seam_skip)

    def _predict_clip(self, frames, n_future, progress=None):
        pred = self.predict(frames[..., self.input_columns], n_future, progress)
        return fill_predicted_columns(frames, pred, self.output_columns)
