"""The self-check (core/selfcheck.py, planning.self_check) on the bundled CMU model's network and real
CMU frames (the shipped walk, 60 fps). The bundled file trusts its check nowhere (s = 0: it failed
docs/benchmarks/default_per_set.md's rule in angles), so the mechanism is tested with the table it
had before (TABLE)."""
import os

import numpy as np
import pytest

from pvred_blender.core import modelfile, planning, rotations, selfcheck, skeletons
from pvred_blender.core.engine import Engine
from pvred_blender.core.errors import PVREDError
from pvred_blender.core.modelfile import ModelFile, load_model
from tests.helpers import joint_position_errors, plain_and_checked, random_model_file

MODEL = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "pvred_blender", "models", "cmu.npz")
CMU = skeletons.CMU
FPS = 60.0
CONTEXT = 50


TABLE = [[0.04, 1.0], [0.08, 1.0], [0.16, 0.65], [0.32, 0.0], [0.56, 0.0], [1.0, 0.0]]


@pytest.fixture(scope="module")
def engine():
    mf = load_model(MODEL)
    return Engine(ModelFile(dict(mf.meta, inference={**mf.meta["inference"], "self_check_shrink": TABLE}),
                            mf.weights, mf.path))


def test_the_bundled_cmu_model_trusts_its_check_nowhere():
    assert all(s == 0 for _, s in load_model(MODEL).meta["inference"]["self_check_shrink"])


def _value(G, c, w):
    return w @ G @ w - 2 * c @ w


def test_simplex_least_squares_is_the_constrained_minimum(rng):
    grid = np.array([(a, b, 1 - a - b) for a in np.linspace(0, 1, 51) for b in np.linspace(0, 1 - a, 51)])
    for _ in range(20):
        A, y = rng.normal(size=(30, 3)), rng.normal(size=30)
        A[:, 2] = A[:, 1] + 0.01 * rng.normal(size=30)  # nearly collinear candidates, as the floors can be
        G, c = A.T @ A, A.T @ y
        w = selfcheck.simplex_least_squares(G, c)
        assert np.all(w >= 0) and abs(w.sum() - 1) < 1e-12
        best_on_grid = min(_value(G, c, g) for g in grid)
        assert _value(G, c, w) <= best_on_grid + 1e-9


def test_fit_weights_pick_the_candidate_that_was_right(rng):
    predicted = rng.normal(size=(3, 4, 6, CMU.n_joints, 3))
    for k in range(3):
        weights = selfcheck.fit_weights(predicted, predicted[k])
        np.testing.assert_allclose(weights, np.tile(np.eye(3)[k], (6, 1)), atol=1e-6)


def test_combine_with_one_weight_is_that_candidate(cmu_clip):
    q = rotations.expmap_to_quat(cmu_clip[::2][:30, 3:].reshape(30, CMU.n_joints, 3))
    candidates = np.stack([q[:10], -q[10:20], q[20:30]])  # the sign of a quaternion must not matter
    for k in range(3):
        out = selfcheck.combine(candidates, np.tile(np.eye(3)[k], (10, 1)))
        np.testing.assert_allclose(np.abs(np.sum(out * candidates[k], axis=-1)), 1.0, atol=1e-12)


def _constant_velocity_clip(cmu_clip, n):
    """Every joint of the real walk's pose turning on at a constant angular velocity (half the
    walk's own velocity at that frame): Linear continuation is exact, and no training clip moves so."""
    clip = cmu_clip[::2]
    q0, q1 = (rotations.expmap_to_quat(clip[i, 3:].reshape(CMU.n_joints, 3)) for i in (100, 101))
    step = rotations.quat_power(rotations.quat_multiply(q1, rotations.quat_conjugate(q0)), 0.5)
    t = np.arange(n, dtype=np.float64)[:, None]
    q = rotations.quat_multiply(rotations.quat_power(step[None], t), q0[None])
    frames = np.repeat(clip[100:101], n, axis=0)
    frames[:, 3:] = rotations.quat_to_expmap(q).reshape(n, -1)
    return frames


def test_on_motion_unlike_training_the_check_leans_on_the_floor_that_was_right(engine, cmu_clip):
    n_history, n_future = selfcheck.history_frames(CONTEXT, FPS), 60
    frames = _constant_velocity_clip(cmu_clip, n_history + n_future)
    plain, checked, check, truth, window = plain_and_checked(engine, frames, n_history, n_future)
    assert check.cuts == selfcheck.CUTS and check.context == CONTEXT
    fitted = check.fitted_for(n_future)
    assert np.all(fitted[:, 1] > 0.9), fitted[:, 1].min()  # Linear continuation was exact on the past
    e_plain, e_checked = joint_position_errors(CMU, plain, truth), joint_position_errors(CMU, checked, truth)
    s = selfcheck.shrink_at(np.arange(1, n_future + 1) / FPS, check.shrink)
    trusted = s > 0  # the bundled CMU model's table trusts its backtests up to about 0.3 s
    assert trusted[:10].all() and np.all(e_checked[trusted] < e_plain[trusted])
    assert np.all(e_checked <= e_plain + 1e-9)
    fully = planning.checked_joints(plain, window.frames(n_history - CONTEXT, n_history), check,
                                     shrink=((0.0, 1.0), (1.0, 1.0)))  # the least-squares weights themselves
    assert np.all(joint_position_errors(CMU, fully, truth) < 0.5 * e_plain)
    weights = check.weights_for(n_future)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0)
    np.testing.assert_allclose(weights[:, 0], 1 - s + s * fitted[:, 0])


def test_the_seam_skip_joints_keep_the_networks_rotations(cmu_clip):
    """A model file with seam_skip: the check fits every other joint and blends those whose rotation
    moves a fitted joint; the skipped ones (hands, toes), the right foot (it moves only skipped
    toes) and the end joints come out exactly as the network predicted them."""
    mf = load_model(MODEL)
    skip = ["lhand", "lfingers", "lthumb", "rtoes", "rtoes_end"]
    engine = Engine(ModelFile(dict(mf.meta, inference={**mf.meta["inference"], "self_check_shrink": TABLE,
                                                       "seam_skip": skip}), mf.weights, mf.path))
    n_history, n_future = selfcheck.history_frames(CONTEXT, FPS), 30
    frames = _constant_velocity_clip(cmu_clip, n_history + n_future)
    plain, checked, check, truth, _ = plain_and_checked(engine, frames, n_history, n_future)
    kept_names = skip + ["rfoot"] + [n for n in CMU.joint_names if n.endswith("_end") and n not in skip]
    skipped = [CMU.joint_names.index(name) for name in kept_names]
    assert sorted(set(range(CMU.n_joints)) - set(check.blended_joints)) == sorted(skipped)
    assert CMU.joint_names.index("lwrist") in check.blended_joints  # it moves the left thumb, fitted
    np.testing.assert_array_equal(checked[:, skipped], plain[:, skipped])
    kept = np.setdiff1d(np.arange(CMU.n_joints), skipped)
    assert np.abs(checked[:10, kept] - plain[:10, kept]).max() > 1e-3  # the others were blended
    e_plain, e_checked = joint_position_errors(CMU, plain, truth), joint_position_errors(CMU, checked, truth)
    assert np.all(e_checked[:10] < e_plain[:10])


def test_on_the_real_walk_the_first_frames_get_closer(engine, cmu_clip):
    """Measured on the validation data (BENCHMARKS.md, "Self-check"): Linear continuation beats
    the network at 80 ms on CMU walking, the check finds that on the walk's own past."""
    clip = cmu_clip[::2]  # 165 frames: 95 read + 30 predicted leave room for 3 windows (one backtest each)
    n_future = 30
    n_history = CONTEXT + n_future + int(round(selfcheck.CUT_SPREAD_S * FPS))
    at_80ms = int(round(0.08 * FPS)) - 1
    gains = []
    for end in range(n_history, len(clip) - n_future + 1, 20):
        plain, checked, _, truth, _ = plain_and_checked(engine, clip[end - n_history:end + n_future], n_history,
                                                         n_future)
        gains.append(joint_position_errors(CMU, plain, truth)[at_80ms]
                     - joint_position_errors(CMU, checked, truth)[at_80ms])
    assert len(gains) >= 3 and np.mean(gains) > 0


def test_too_little_motion_for_a_check_is_plain_pvred(engine, cmu_clip):
    frames = cmu_clip[::2][:12]
    window = planning.window_from_clip(CMU, frames, FPS)
    plain = planning.predicted_joints(engine.predict_clip(frames, 30), CMU, window)
    check = planning.self_check(engine, window, 12, 10)  # 12 observed, 10 needed: 2 left, MIN_HORIZON 2 ...
    assert check.cuts <= 1
    short = planning.self_check(engine, window.frames(1, 12), 11, 10)  # ... 1 left: no check
    assert short.cuts == 0 and "too little motion" in short.summary(30)
    same = rotations.expmap_to_quat(planning.checked_joints(plain, window, short))
    np.testing.assert_allclose(np.abs(np.sum(same * rotations.expmap_to_quat(plain), axis=-1)), 1.0, atol=1e-12)


def test_the_model_files_trust_table_is_used_and_checked(tmp_path, engine, cmu_clip):
    """model.export --self-check-shrink writes the table the check then uses; a bad table is
    refused in one line with no file written."""
    from model import export
    out = tmp_path / "trust.npz"
    assert export.main([MODEL, str(out), "--self-check-shrink", "0.04:1,0.5:0"]) == 0
    mf = modelfile.load_model(str(out))
    assert mf.meta["inference"]["self_check_shrink"] == [[0.04, 1.0], [0.5, 0.0]]
    frames = cmu_clip[::2][:CONTEXT + 60 + 15]
    window = planning.window_from_clip(CMU, frames, FPS)
    check = planning.self_check(Engine(mf), window, CONTEXT, 10)
    s = selfcheck.shrink_at(np.arange(1, 61) / FPS, check.shrink)
    assert s[0] == 1.0 and s[-1] == 0.0
    np.testing.assert_array_equal(check.weights_for(60)[30:], np.tile([1.0, 0.0, 0.0], (30, 1)))  # past 0.5 s: plain
    for bad in ("0.5:1,0.04:1", "0.04:2", "0.04", "a:b"):
        with pytest.raises(PVREDError, match="self-check-shrink"):
            export.main([MODEL, str(tmp_path / "bad.npz"), "--self-check-shrink", bad])
        assert not (tmp_path / "bad.npz").exists()
    meta = dict(mf.meta, inference={"self_check_shrink": [[0.1, 1.5]]})
    with pytest.raises(PVREDError, match="bad inference settings"):
        modelfile.save_model(str(tmp_path / "bad.npz"), mf.weights, meta)


def test_past_the_checked_horizon_linear_hands_over_to_the_network(engine, cmu_clip):
    """A clip of 14 frames checks 4 frames ahead; a second's prediction keeps the last checked
    weights, Linear's share moving to the network over the next 4 frames, with no jump."""
    window = planning.window_from_clip(CMU, cmu_clip[::2][:14], FPS)
    check = planning.self_check(engine, window, 14, 10)
    H = len(check.weights)
    assert H == 4 and check.cuts == 1
    w = check.fitted_for(60)
    np.testing.assert_array_equal(w[:H], check.weights)
    np.testing.assert_allclose(w[2 * H - 1:, 1], 0.0, atol=1e-15)
    np.testing.assert_allclose(w[2 * H - 1:, 2], check.weights[-1, 2])
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    largest_checked_step = np.abs(np.diff(check.weights, axis=0)).max()
    assert np.abs(np.diff(w, axis=0)).max() <= max(check.weights[-1, 1] / H, largest_checked_step) + 1e-12
    assert np.all(np.diff(w[H - 1:, 1]) <= 1e-15)  # Linear's share only shrinks


def test_the_blend_has_no_jump_when_a_candidate_drifts_half_a_turn_away():
    """A root turning on at 60 degrees a second against a held one: after 3 s they are 180 degrees
    apart, and the blend must keep turning smoothly (no sign flip of one candidate)."""
    t = np.arange(1, 241) / 60.0
    turning = rotations.expmap_to_quat(np.stack([np.zeros_like(t), np.radians(60.0) * t, np.zeros_like(t)], -1))
    held = np.tile([1.0, 0.0, 0.0, 0.0], (240, 1))
    candidates = np.stack([turning, turning, held])[:, :, None]  # (3, n, 1 joint, 4)
    out = selfcheck.combine(candidates, np.tile([0.8, 0.0, 0.2], (240, 1)))[:, 0]
    step = 2 * np.degrees(np.arccos(np.clip(np.abs(np.sum(out[1:] * out[:-1], -1)), 0, 1)))
    assert step.max() < 2.0, step.max()  # about 0.8 degrees a frame; a flip would be tens
    opposite = selfcheck.combine(np.stack([turning, -held, held])[:, :1, None], np.array([[0.0, 0.5, 0.5]]))
    assert np.all(np.isfinite(opposite))


def test_the_first_frames_do_not_depend_on_how_many_are_asked_for(engine, cmu_clip):
    frames = cmu_clip[::2][:CONTEXT + 60 + 15]
    window = planning.window_from_clip(CMU, frames, FPS)
    a = planning.self_check(engine, window, CONTEXT, 10)
    context = window.frames(15 + 60, len(frames))
    few = planning.checked_joints(planning.predicted_joints(engine.predict_clip(context.clip, 6), CMU, context),
                                   context, a)
    many = planning.checked_joints(planning.predicted_joints(engine.predict_clip(context.clip, 60), CMU, context),
                                    context, a)
    np.testing.assert_allclose(few, many[:6], atol=1e-9)


def test_a_human36m_window_backtests_with_its_root_increments(shared_data):
    """Human3.6M stores the root as increments: each cut's sub-window must give the absolute root
    the network's increments start from. The true future fed as a 'prediction' gives back the
    observed joints exactly, and the bundled model's check runs on real S11 walking."""
    from model import data
    skel = skeletons.H36M
    seq = data.load_h36m(shared_data, [11], actions=["walking"])[0].frames
    window = planning.window_from_clip(skel, seq[100:200], 25.0)
    e = 60
    truth = planning.predicted_joints(seq[100 + e + 1:100 + e + 21], skel, window.frames(0, e + 1))
    q, want = rotations.expmap_to_quat(truth), rotations.expmap_to_quat(window.joint_expmaps[e + 1:e + 21])
    np.testing.assert_allclose(np.abs(np.sum(q * want, -1)), 1.0, atol=1e-9)
    h36m = Engine(os.path.join(os.path.dirname(MODEL), "h36m.npz"))
    check = planning.self_check(h36m, window, 50, 10)
    assert check.cuts == 7 and len(check.weights) == 25  # 0.25 s at 25 fps: 7 distinct cut frames
    assert np.all(np.isfinite(check.weights)) and np.allclose(check.weights.sum(1), 1.0)


def test_the_linear_candidate_over_k_frames(tmp_path, cmu_clip):
    """continuations(frame k back, last, n, k) keeps the mean angular velocity of the last k frames:
    on motion turning at a constant speed any k gives the same Linear candidate, on the real walk
    it differs; the model file's self_check_linear_frames sets k (loader and export refuse bad
    values in one line, writing nothing)."""
    steady = rotations.expmap_to_quat(_constant_velocity_clip(cmu_clip, 8)[:, 3:].reshape(8, CMU.n_joints, 3))
    one, _ = selfcheck.continuations(steady[-2], steady[-1], 5)
    four, hold = selfcheck.continuations(steady[-5], steady[-1], 5, 4)
    np.testing.assert_allclose(np.abs(np.sum(one * four, axis=-1)), 1.0, atol=1e-9)
    np.testing.assert_allclose(hold, np.repeat(steady[-1:], 5, axis=0))
    walk = rotations.expmap_to_quat(cmu_clip[96:101, 3:].reshape(5, CMU.n_joints, 3))
    a, _ = selfcheck.continuations(walk[-2], walk[-1], 5)
    b, _ = selfcheck.continuations(walk[-5], walk[-1], 5, 4)
    assert np.abs(np.sum(a * b, axis=-1)).min() < 1 - 1e-6
    from model.export import main as export_main
    random_model_file(tmp_path / "m.npz", out_scale=0.1)
    assert Engine(str(tmp_path / "m.npz")).self_check_linear_frames == 1
    export_main([str(tmp_path / "m.npz"), str(tmp_path / "k.npz"), "--self-check-linear-frames", "3"])
    assert Engine(str(tmp_path / "k.npz")).self_check_linear_frames == 3
    with pytest.raises(PVREDError, match="--self-check-linear-frames must be a whole number from 1 to 8, got 9"):
        export_main([str(tmp_path / "m.npz"), str(tmp_path / "bad.npz"), "--self-check-linear-frames", "9"])
    mf = load_model(str(tmp_path / "m.npz"))
    for bad in (0, 9, 2.5, True, "2"):
        with pytest.raises(PVREDError, match="self_check_linear_frames a whole number from 1 to 8") as err:
            modelfile.save_model(str(tmp_path / "bad.npz"), mf.weights,
                                 dict(mf.meta, inference={"self_check_linear_frames": bad}))
        assert "\n" not in str(err.value)
    assert not (tmp_path / "bad.npz").exists()


def test_a_linear_span_longer_than_the_observation_uses_what_was_observed(cmu_clip):
    """floors_after never reads a frame after `end` nor wraps round: with fewer frames before the
    end than the span, the velocity is over the frames there are."""
    q = rotations.expmap_to_quat(cmu_clip[:6, 3:].reshape(6, CMU.n_joints, 3))
    short, _ = selfcheck.floors_after(q, 2, 4, span=8)
    exact, _ = selfcheck.continuations(q[0], q[2], 4, 2)
    np.testing.assert_allclose(short, exact)
    late = q.copy()
    late[3:] = rotations.expmap_to_quat(cmu_clip[200:203, 3:].reshape(3, CMU.n_joints, 3))
    np.testing.assert_allclose(selfcheck.floors_after(late, 2, 4, span=8)[0], short)  # later frames unread
