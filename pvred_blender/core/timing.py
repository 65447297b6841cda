"""Frame-rate conversion between scene frames and a model's frames (its file's fps: Human3.6M 25,
CMU 60) (numpy)."""
import numpy as np

from . import rotations


def smoothstep(x):
    """An ease over time: 0 at x <= 0, 1 at x >= 1, with zero slope at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def model_step(scene_fps, model_fps=25.0):
    """Scene frames per model frame (24 fps scene: 0.96)."""
    return float(scene_fps) / float(model_fps)


def window_times(end_frame, n, step):
    """n scene-frame times, `step` apart, ending at end_frame (oldest first)."""
    return end_frame - step * np.arange(n - 1, -1, -1, dtype=np.float64)


def resample_linear(src_times, values, dst_times):
    """values (T, ...) at src_times -> dst_times, linear, clamped at the ends."""
    values = np.asarray(values, dtype=np.float64)
    flat = values.reshape(len(values), -1)
    out = np.stack([np.interp(dst_times, src_times, flat[:, k]) for k in range(flat.shape[1])], axis=-1)
    return out.reshape((len(dst_times),) + values.shape[1:])


def resample_quaternions(src_times, quats, dst_times):
    """Quaternions (T, J, 4) -> dst_times by normalised linear interpolation of the
    hemisphere-continuous sequence (frames are 40 ms apart: nlerp ~ slerp to 1e-4 rad)."""
    q = rotations.quat_continuity(quats, axis=0)
    out = resample_linear(src_times, q, dst_times)
    return out / np.linalg.norm(out, axis=-1, keepdims=True)
