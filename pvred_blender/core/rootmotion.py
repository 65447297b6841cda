"""Root position and orientation: the datasets' conventions and the continuation of root motion.

Arrays use the dataset convention: positions (T, 3) in dataset axes and units, orientations as
row-vector matrices G (T, 3, 3) (a body-frame vector v is v @ G in the world; G = Rodrigues(e_0)).

Human3.6M ("increment" skeletons) stores, at 50 fps, the rotation D and position step d since the
previous frame: G_t = D_t G_(t-1), p_t = p_(t-1) + G_(t-1)^T d_t. At 25 fps every second frame
is kept, so one 25 fps step holds two such increments: G_t = D_t^2 G_(t-1), p_t = p_(t-1) + 2 G_(t-1)^T d_t.
Before a clip's first frame the state is the identity at the origin unless `initial` says otherwise.
"""
import numpy as np

from . import rotations

STEPS_PER_FRAME = 2  # 50 fps increments sampled at 25 fps


def _initial_state(initial):
    """(position, orientation) before a clip's first frame: the origin and identity unless given."""
    if initial is None:
        return np.zeros(3), np.eye(3)
    return np.asarray(initial[0], float), np.asarray(initial[1], float)


def absolute_root(root_columns, skeleton, initial=None):
    """Clip columns 0:6 (T, 6) -> (positions (T, 3), orientations G (T, 3, 3))."""
    root_columns = np.asarray(root_columns, dtype=np.float64)
    if skeleton.root_rotation == "absolute":
        return root_columns[:, :3].copy(), rotations.expmap_to_rotmat(root_columns[:, 3:6])
    p_prev, G_prev = _initial_state(initial)
    T = len(root_columns)
    pos, rot = np.empty((T, 3)), np.empty((T, 3, 3))
    D = rotations.expmap_to_rotmat(STEPS_PER_FRAME * root_columns[:, 3:6])  # same axis: D^2 = exp(2 e)
    for t in range(T):
        p_prev = p_prev + STEPS_PER_FRAME * (G_prev.T @ root_columns[t, :3])
        G_prev = D[t] @ G_prev
        pos[t], rot[t] = p_prev, G_prev
    return pos, rot


def relative_root(positions, orientations, skeleton, initial=None):
    """Inverse of absolute_root: (positions, G) -> clip columns 0:6 (T, 6)."""
    positions = np.asarray(positions, dtype=np.float64)
    orientations = np.asarray(orientations, dtype=np.float64)
    if skeleton.root_rotation == "absolute":
        return np.concatenate([positions, rotations.rotmat_to_expmap(orientations)], axis=1)
    p0, G0 = _initial_state(initial)
    p_prev = np.concatenate([p0[None], positions[:-1]])
    G_prev = np.concatenate([G0[None], orientations[:-1]])
    out = np.empty((len(positions), 6))
    out[:, :3] = np.einsum("tij,tj->ti", G_prev, positions - p_prev) / STEPS_PER_FRAME
    out[:, 3:6] = rotations.rotmat_to_expmap(orientations @ np.swapaxes(G_prev, -1, -2)) / STEPS_PER_FRAME
    return out


def heading(orientations):
    """Heading angle about the up axis (y): where the body's left-right axis (x) points on the ground."""
    lateral = np.asarray(orientations)[..., 0, :]  # x @ G
    return np.arctan2(-lateral[..., 2], lateral[..., 0])


def yaw_matrix(angle):
    """The turn about the up axis (y) by `angle`, as the right factor of an orientation G: the
    heading (heading()) of G @ yaw_matrix(a) is heading(G) - a."""
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(angle), np.ones_like(angle)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def continue_root(observed_positions, observed_orientations, predicted_orientations, window=25):
    """Root positions for the predicted frames: the mean ground velocity of the last `window`
    observed frames, taken in the heading frame of each frame, applied in the predicted heading
    frames; the height stays at the last observed one.

    A walk that turns keeps walking along its (predicted) facing; one that stands stays put. The
    up component is not continued: a window that ends on the rising half of a bob (or a step up)
    would otherwise float the character up, or sink it through the floor, over a long extension
    (found in a trial: +0.5 m after 5 s on a CC_Base walk).
    """
    obs_p = np.asarray(observed_positions, dtype=np.float64)
    if len(obs_p) < 2:
        return np.repeat(obs_p[-1:], len(predicted_orientations), axis=0)
    w = min(window, len(obs_p) - 1)
    steps = np.diff(obs_p[-w - 1:], axis=0)                          # (w, 3) world steps
    H = yaw_matrix(heading(np.asarray(observed_orientations)[-w - 1:-1]))  # heading at each step's start
    local = np.einsum("tji,tj->ti", H, steps).mean(axis=0)          # H^T step
    local[1] = 0.0                                                    # y is up: the height is held
    Hp = yaw_matrix(heading(np.concatenate([np.asarray(observed_orientations)[-1:], predicted_orientations[:-1]])))
    world_steps = np.einsum("tij,j->ti", Hp, local)
    return obs_p[-1] + np.cumsum(world_steps, axis=0)


def straight_on(times, locations, future_times, to_world, up=2):
    """A bone's location channel (T, 3) at `times` continued to `future_times` at its mean velocity
    over them, with the velocity's vertical part taken out (the height held, as continue_root
    does). to_world (3, 3): a location change in world axes (its rest orientation and the
    object's); up: the world's vertical axis (Blender: z). A parent above the root bone that
    carries the travel (CC_Base's RL_BoneRoot) walks on straight with it."""
    times = np.asarray(times, dtype=np.float64)
    locations = np.asarray(locations, dtype=np.float64)
    if len(times) < 2 or times[-1] <= times[0]:
        return np.repeat(locations[-1:], len(future_times), axis=0)
    velocity = np.asarray(to_world, dtype=np.float64) @ ((locations[-1] - locations[0]) / (times[-1] - times[0]))
    velocity[up] = 0.0
    velocity = np.linalg.pinv(to_world) @ velocity  # pinv: an object scaled to nothing in one axis
    return locations[-1] + (np.asarray(future_times, dtype=np.float64) - times[-1])[:, None] * velocity
