"""Pictures: skeleton filmstrips of observed, predicted and real frames (matplotlib, no Blender)."""
import numpy as np

from pvred_blender.core import rotations, skeletons
from pvred_blender.core.atomic import atomic_path


def _project(skel, frames):
    """Dataset clip (T, columns) -> joint positions seen from the side, root kept at the origin."""
    J = skel.n_joints
    e = frames[:, 3:3 + 3 * J].reshape(len(frames), J, 3)
    pos = skeletons.forward_kinematics(skel, e)
    # side view: the first frame's facing direction across the picture, y up (both datasets are
    # y-up; the rest pose's left-right axis is x, rotated by the root as x @ G_0)
    lateral = _root_x_axis(e[0, 0])
    lateral = np.array([lateral[0], 0.0, lateral[2]])
    forward = np.cross(lateral, [0.0, 1.0, 0.0])
    forward /= np.linalg.norm(forward) + 1e-12
    return pos @ forward, pos[..., 1]


def _root_x_axis(root_expmap):
    """Where the root's rotation takes the x axis, in the dataset's row-vector convention."""
    return np.array([1.0, 0.0, 0.0]) @ rotations.expmap_to_rotmat(root_expmap)


def save_png(fig, path, dpi=100):
    """Write a matplotlib figure atomically (no partial file if anything fails) and close it."""
    import matplotlib.pyplot as plt
    try:
        # savefig picks the format from the name, hence a temporary name ending in .png
        with atomic_path(path, suffix=".tmp.png") as temporary:
            fig.savefig(temporary, dpi=dpi)
    finally:
        plt.close(fig)


def filmstrip(path, skel, rows, fps, every=5, title=None, first_predicted=None):
    """rows: [(label, clip (T, columns) at `fps`), colour)], drawn one row each, a pose every
    `every` frames. With first_predicted, frames before it are drawn in grey in every row but the
    first and the time labels count from it."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = max(len(c) for _, c, _ in rows)
    cols = list(range(0, n, every))
    fig, axes = plt.subplots(len(rows), len(cols), figsize=(1.3 * len(cols), 2.2 * len(rows)), squeeze=False)
    allx, ally = [], []
    proj = []
    for _, clip, _ in rows:
        x, y = _project(skel, clip)
        proj.append((x, y))
        allx.append(x)
        ally.append(y)
    span = 0.55 * max(np.ptp(np.concatenate([a.ravel() for a in allx])),
                      np.ptp(np.concatenate([a.ravel() for a in ally])))
    for r, ((label, clip, colour), (x, y)) in enumerate(zip(rows, proj)):
        for c, f in enumerate(cols):
            ax = axes[r][c]
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_aspect("equal")
            ax.set_xlim(-span, span)
            ax.set_ylim(y.min() - 0.05 * span, y.min() + 2 * span)
            if f < len(clip):
                c = "0.55" if (first_predicted is not None and r > 0 and f < first_predicted) else colour
                for j, p in enumerate(skel.parents):
                    if p >= 0:
                        ax.plot([x[f, p], x[f, j]], [y[f, p], y[f, j]], color=c, lw=1.5)
            if r == 0:
                ms = round(((f - first_predicted + 1) if first_predicted is not None else f) * 1000 / fps)
                ax.set_title(f"{ms:+d} ms", fontsize=7)
        axes[r][0].set_ylabel(label, fontsize=8)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    save_png(fig, path, dpi=90)
