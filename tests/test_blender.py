"""Runs tests/blender/suite.py, rig_suite.py, ux_suite.py and fill_suite.py inside real Blender:
Debian's 3.4 executable and the PyPI bpy 4.5 and 5.0 modules (installed by
scripts/setup_blender.sh), one process per build, and reports each check as its own test. User
configuration is isolated in a temporary folder. Every test here runs Blender (marker `blender`:
bash scripts/test.sh --fast leaves them out)."""
import ast
import json
import os
import subprocess

import pytest

from pvred_blender.core import clips, skeletons
from tests.helpers import random_model_file
from tests.paths import ROOT, SHARED_DATA, skip_without_data

SUITES = [os.path.join(ROOT, "tests", "blender", name)
          for name in ("suite.py", "rig_suite.py", "ux_suite.py", "fill_suite.py")]
BUILDS = {
    "blender-3.4": ["blender", "-b", "--factory-startup", "--python", "{suite}", "--"],
    "bpy-4.5": [os.path.join(ROOT, ".venv-bpy45", "bin", "python"), "{suite}"],
    "bpy-5.0": [os.path.join(ROOT, ".venv-bpy50", "bin", "python"), "{suite}"],
}
pytestmark = pytest.mark.blender
CHECKS = [f"{os.path.basename(suite)[:-3]}:{n.name}" for suite in SUITES for n in ast.parse(open(suite).read()).body
          if isinstance(n, ast.FunctionDef) and n.name.startswith("check_")]


def blender_env(tmp):
    env = dict(os.environ)
    env.update(BLENDER_USER_RESOURCES=os.path.join(tmp, "resources"), BLENDER_USER_CONFIG=os.path.join(tmp, "config"),
               BLENDER_USER_SCRIPTS=os.path.join(tmp, "scripts"), PVRED_TEST_TMP=tmp)
    return env


def module_env(tmp):
    """blender_env, with the repository on PYTHONPATH: `python -m bench.NAME` from a scratch folder."""
    return blender_env(tmp) | {"PYTHONPATH": ROOT}


@pytest.fixture(scope="session")
def blender_inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("blender_inputs")
    # like a trained model, the CMU one keeps always-zero joints (hip joints, clavicles, ends) at zero
    sample_path = os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz")
    sample = clips.read_clip(sample_path, skeletons.CMU.n_columns)
    random_model_file(d / "cmu.npz", skeletons.CMU, hidden=64, out_scale=0.1, seed=1, mask=sample[:, 3:].std(0) >= 1e-4)
    random_model_file(d / "h36m.npz", skeletons.H36M, hidden=64, out_scale=0.1, seed=2)
    # the suites' Human3.6M checks skip when the clip is missing (fail with PVRED_REQUIRE_DATA=1)
    clip = os.path.join(SHARED_DATA, "h3.6m", "dataset", "S11", "walking_1.txt.gz")
    return {"PVRED_TEST_CMU_MODEL": str(d / "cmu.npz"), "PVRED_TEST_H36M_MODEL": str(d / "h36m.npz"),
            "PVRED_TEST_H36M_CLIP": clip} | bvh_trained_model(d)


def bvh_trained_model(d):
    """A folder of two BVH files of one made-up skeleton (own names, XZY channels, 50 fps) and a
    small model trained on it with `python -m model.train --bvh-dir` (about 10 s)."""
    from model import bvh, data
    folder = d / "my_bvh"
    folder.mkdir()
    S = skeletons.CMU
    clip = clips.read_clip(os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz"), S.n_columns)
    names = {j: "my_" + j for k, j in enumerate(S.joint_names) if S.children(k) or k == 0}
    bvh.write_bvh(folder / "take_0.bvh", S, clip[:220], 50, names, "XZY")
    bvh.write_bvh(folder / "take_1.bvh", S, clip[110:], 50, names, "XZY")
    out = d / "my_bvh.npz"
    r = subprocess.run([os.path.join(ROOT, ".venv", "bin", "python"), "-m", "model.train", "--bvh-dir", str(folder),
                        "--out", str(out), "--hidden-size", "32", "--iterations", "30", "--batch-size", "16",
                        "--val-every", "30", "--val-windows", "4", "--threads", "1"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    _, last, fps = bvh.read_bvh(folder / "take_1.bvh")
    clips.write_clip(d / "take_1_expected.txt", last[::data.bvh_step(fps)])
    return {"PVRED_TEST_BVH_DIR": str(folder), "PVRED_TEST_BVH_MODEL": str(out),
            "PVRED_TEST_BVH_CLIP": str(d / "take_1_expected.txt")}


_results = {}


def run_suite(build, suite, inputs, tmp):
    """One Blender process per build and suite file runs all its checks."""
    if (build, suite) not in _results:
        cmd = [part.format(suite=os.path.join(ROOT, "tests", "blender", suite + ".py")) for part in BUILDS[build]]
        exe = cmd[0]
        if not (os.path.isfile(exe) or subprocess.run(["which", exe], capture_output=True).returncode == 0):
            pytest.fail(f"{build} is not installed: run bash scripts/setup_blender.sh")
        out = os.path.join(tmp, f"{build}_{suite}.json")
        env = blender_env(tmp) | inputs
        r = subprocess.run(cmd + [out], env=env, capture_output=True, text=True, timeout=900, cwd=tmp)
        if not os.path.isfile(out):
            pytest.fail(f"{build} wrote no results (exit {r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
        with open(out) as f:
            _results[(build, suite)] = json.load(f)
    return _results[(build, suite)]


@pytest.mark.parametrize("check", CHECKS)
@pytest.mark.parametrize("build", list(BUILDS))
def test_in_blender(build, check, blender_inputs, tmp_path_factory):
    tmp = str(tmp_path_factory.getbasetemp() / f"blender_{build}")
    os.makedirs(tmp, exist_ok=True)
    suite, name = check.split(":")
    res = run_suite(build, suite, blender_inputs, tmp)
    outcome = res["results"][name]
    if outcome.startswith("skip:"):
        pytest.skip(outcome)
    assert outcome == "ok", f"{build} ({res['version']}):\n{outcome}"


INSTALL = os.path.join(ROOT, "tests", "blender", "install_check.py")


@pytest.fixture(scope="session")
def built_zip(tmp_path_factory):
    from scripts import build_extension
    return build_extension.build(str(tmp_path_factory.mktemp("dist")))


def test_zip_passes_the_extension_validator(built_zip):
    scripts = os.path.join(ROOT, ".venv-bpy50", "lib", "python3.11", "site-packages", "bpy", "5.0", "scripts")
    r = subprocess.run([os.path.join(ROOT, ".venv-bpy50", "bin", "python"),
                        os.path.join(scripts, "addons_core", "bl_pkg", "cli", "blender_ext.py"), "validate",
                        "--valid-tags", os.path.join(scripts, "modules", "_bpy_internal", "extensions", "tags.py"),
                        built_zip],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "Success" in r.stdout, r.stdout + r.stderr
    import zipfile
    names = zipfile.ZipFile(built_zip).namelist()
    assert {"pvred_blender/__init__.py", "pvred_blender/blender_manifest.toml", "pvred_blender/LICENSE",
            "pvred_blender/COPYING"} <= set(names)
    assert all(n.startswith("pvred_blender/") for n in names) and not any("__pycache__" in n for n in names)


@pytest.mark.parametrize("build", list(BUILDS))
def test_install_zip_and_run(build, built_zip, blender_inputs, tmp_path):
    cmd = [c.format(suite=INSTALL) for c in BUILDS[build]]
    out = tmp_path / "install.json"
    r = subprocess.run(cmd + [built_zip, blender_inputs["PVRED_TEST_CMU_MODEL"], str(out)],
                       env=blender_env(str(tmp_path)), capture_output=True, text=True, timeout=300, cwd=str(tmp_path))
    assert out.is_file(), r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(out.read_text())
    assert res["ok"], res.get("error")
    assert res["api_error"] == "no active object: select an armature"
    # Preferences > Add-ons lists it (3.4 reads bl_info from the file: a docstring line starting
    # with "bl_info" made it print a syntax error and list "Missing script files")
    printed = r.stdout + r.stderr
    assert "Syntax error" not in printed and "Missing script files" not in printed, printed[-2000:]
    if build == "blender-3.4":
        assert res["listed"] == {"name": "PVRED Extend Motion", "category": "Animation"}, res


@pytest.mark.parametrize("early", ["", "early"], ids=["imported-after-install", "imported-before-install"])
@pytest.mark.parametrize("build", ["blender-3.4", "bpy-5.0"])
def test_installed_extension_and_repository_on_pythonpath_are_one_package(build, early, built_zip, blender_inputs,
                                                                         tmp_path):
    """With the repository on PYTHONPATH and the zip installed, the operators and
    `import pvred_blender.api` use one copy of the package (one PVREDError class, one model cache)."""
    cmd = [c.format(suite=INSTALL) for c in BUILDS[build]]
    out = tmp_path / "install.json"
    env = blender_env(str(tmp_path)) | {"PYTHONPATH": ROOT}
    r = subprocess.run(cmd + [built_zip, blender_inputs["PVRED_TEST_CMU_MODEL"], str(out), early], env=env,
                       capture_output=True, text=True, timeout=300, cwd=str(tmp_path))
    assert out.is_file(), r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(out.read_text())
    assert res["ok"], res.get("error")
    from_repository = os.path.dirname(os.path.dirname(res["api_file"])) == ROOT
    if build != "blender-3.4":  # 3.4's legacy add-on is itself `pvred_blender`: sys.path order picks the copy
        assert from_repository == bool(early), res["api_file"]  # the copy imported first is the one


def _python_expr_cmd(build, blend, expr):
    if build == "blender-3.4":
        return ["blender", "-b", blend, "--python-expr", expr]
    return [BUILDS[build][0], "-c", f"import bpy; bpy.ops.wm.open_mainfile(filepath={blend!r})\n{expr}"]


@pytest.mark.parametrize("build", list(BUILDS))
def test_main_job_scene_and_batch_mode(build, tmp_path):
    """The sample scene (the README's first command runs it in 3.4), then the README's batch
    one-liner on the saved .blend with the package on PYTHONPATH."""
    if not os.path.isfile(os.path.join(ROOT, "pvred_blender", "models", "cmu.npz")):
        pytest.fail("the bundled CMU model is missing")
    env = blender_env(str(tmp_path)) | {"PYTHONPATH": ROOT}
    cmd = [c.format(suite=os.path.join(ROOT, "demo", "sample_scene.py")) for c in BUILDS[build]]
    r = subprocess.run(cmd + ["out"], env=env, capture_output=True, text=True, timeout=300, cwd=str(tmp_path))
    blend = tmp_path / "out" / "sample_extended.blend"  # a relative folder, as scripts/demo.sh passes
    assert blend.is_file(), r.stdout[-2000:] + r.stderr[-2000:]
    expr = ("import bpy, pvred_blender.api as p; s = p.extend_motion(bpy.data.objects['Armature'], 10, model='cmu'); "
            "print('SUMMARY', s['report']); bpy.ops.wm.save_mainfile()")
    r = subprocess.run(_python_expr_cmd(build, str(blend), expr), env=env, capture_output=True, text=True, timeout=300)
    assert "SUMMARY Extended 38 bones by 10 frames (0.2 s) with the CMU model" in r.stdout, (
        r.stdout[-2000:] + r.stderr[-2000:])
    check = ("import bpy; ad = bpy.data.objects['Armature'].animation_data; import pvred_blender.compat as c; "
             "fc = c.find_fcurve(bpy.data.objects['Armature'], 'pose.bones[\"root\"].location', 0); "
             "print('LAST', fc.keyframe_points[-1].co[0])")
    r = subprocess.run(_python_expr_cmd(build, str(blend), check), env=env, capture_output=True, text=True, timeout=300)
    # 90 keyed frames, 60 (one second at the CMU model's 60 fps) from the sample scene, 10 from the batch call
    assert "LAST 160.0" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]


def test_undo_restores_the_scene_in_one_step(blender_inputs, tmp_path):
    """Blender 3.4 with a window (Xvfb): the only build here that has an undo stack; the click
    also redraws the window's editors, the Dope Sheet among them. Fill Gap is one step too."""
    out = tmp_path / "undo.json"
    cmd = ["xvfb-run", "-a", "blender", "--factory-startup", "--python",
           os.path.join(ROOT, "tests", "blender", "undo_check.py"), "--",
           blender_inputs["PVRED_TEST_CMU_MODEL"], str(out)]
    r = subprocess.run(cmd, env=blender_env(str(tmp_path)), capture_output=True, text=True, timeout=300,
                       cwd=str(tmp_path))
    assert out.is_file(), r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(out.read_text())
    assert "DOPESHEET_EDITOR" in res.pop("redrawn", []), res
    assert res == {"finished": True, "changed": True, "restored": True, "preview_steps": True, "fill_step": True}, res


def test_a_click_runs_in_parts_and_esc_stops_it_with_nothing_changed(blender_inputs, tmp_path):
    """Blender 3.4 with a window (Xvfb, simulated input): a click on Extend Motion (30 s with Reduce
    Keys) returns to the window while it works, one part per timer tick, so its progress shows;
    Esc stops it with no key, marker or End frame changed; left alone it keys every frame."""
    out = tmp_path / "modal.json"
    cmd = ["xvfb-run", "-a", "blender", "--factory-startup", "--enable-event-simulate", "--python",
           os.path.join(ROOT, "tests", "blender", "modal_check.py"), "--", blender_inputs["PVRED_TEST_CMU_MODEL"],
           str(out)]
    r = subprocess.run(cmd, env=blender_env(str(tmp_path)), capture_output=True, text=True, timeout=300,
                       cwd=str(tmp_path))
    assert out.is_file(), r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(out.read_text())
    assert "error" not in res, res.get("error")
    assert res["first_click"] == ["RUNNING_MODAL"] and res["running_before_esc"], res
    assert res["stopped_by_esc"] and res["nothing_changed"], res
    assert res["second_click"] == ["RUNNING_MODAL"] and res["ticks"] >= 1 and res["keyed_frames"] == 1800, res


def test_external_motion_benchmark_runs_fast(tmp_path):
    """python -m bench.external_motion in bpy 5.0 on one walk file, 2 windows: every row present (the
    default call too: automatic mapping maps CC_Base), numbers finite and positive, holding the
    pose drifts with the horizon, and the CMU model with the hand mapping is close at 80 ms."""
    import math
    data = os.path.join(SHARED_DATA, "external", "cc_base_cmu")
    if not os.path.isfile(os.path.join(data, "007_04.bvh")):
        skip_without_data(f"no external motion data at {data} (no 007_04.bvh)")
    out = tmp_path / "external.json"
    cmd = [os.path.join(ROOT, ".venv-bpy50", "bin", "python"), "-m", "bench.external_motion",
           "--data", data, "--files", "007_04", "--windows", "2", "--json", str(out)]
    r = subprocess.run(cmd, env=module_env(str(tmp_path)), capture_output=True, text=True, timeout=120,
                       cwd=str(tmp_path))
    assert out.is_file(), r.stdout[-2000:] + r.stderr[-2000:]
    table = json.loads(out.read_text())["tables"]["all"]
    assert table["windows"] == 2
    rows = table["rows"]
    assert set(rows) == {"default call", "default call, self-check off (plain PVRED)",
                         "CMU model, automatic mapping", "CMU model, hand mapping",
                         "Human3.6M model, hand mapping", "Blender: Linear extrapolation", "zero-velocity"}
    for name, row in rows.items():  # the default call maps CC_Base by itself: no row is refused
        values = list(row["errors"].values()) + [row["vs_zero_velocity"]]
        assert len(values) == 7 and all(math.isfinite(v) and v > 0 for v in values), (name, row)
        assert row["refused_windows"] == 0, (name, row)
    zero, cmu = rows["zero-velocity"]["errors"], rows["CMU model, hand mapping"]["errors"]
    assert zero["80"] < zero["1000"], zero
    assert cmu["80"] < zero["400"], (cmu, zero)


def test_the_longest_extension_stays_under_500_mb(tmp_path):
    """The most one call accepts (two minutes at 60 fps on the 38-bone CMU armature), in bpy 5.0:
    peak memory of the whole process under 500 MB (an hour at 25 fps took 1.6 GB)."""
    out = tmp_path / "longest.json"
    cmd = [os.path.join(ROOT, ".venv-bpy50", "bin", "python"), "-m", "bench.longest_call", str(out)]
    r = subprocess.run(cmd, env=module_env(str(tmp_path)), capture_output=True, text=True, timeout=300,
                       cwd=str(tmp_path))
    assert out.is_file(), r.stdout[-2000:] + r.stderr[-2000:]
    result = json.loads(out.read_text())
    assert result["keyed_frames"] == result["frames"] == 7200 and result["bones"] == 38, result
    assert result["peak_rss_mb"] < 500, result


def test_readme_screenshots_are_made_under_xvfb(tmp_path):
    """docs/screenshots.py in Blender 3.4 with a window: the panel, the predicted keys and the Pose
    menu are drawn (a Python error while drawing the panel would print a traceback)."""
    out = tmp_path / "img"
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1200x800x24", "blender", "--factory-startup", "--python",
           os.path.join(ROOT, "docs", "screenshots.py"), "--", str(out)]
    r = subprocess.run(cmd, env=blender_env(str(tmp_path)), capture_output=True, text=True, timeout=300,
                       cwd=str(tmp_path))
    log = r.stdout + r.stderr
    made = sorted(p.name for p in out.glob("*.png"))
    assert made == ["panel.png", "pose_menu.png", "predicted_keys.png"], log[-2000:]
    assert "Traceback" not in log and "Error" not in log.replace("Errors", ""), log[-2000:]
    assert "kept" in log and "rotation keys" in log, log[-2000:]  # the click reduced the keys
    assert "labels cut: none" in log, log[-2000:]  # every setting's label fits its column


def test_inbetween_benchmark_runs_fast(tmp_path):
    """python -m bench.inbetween in bpy 5.0 on S11 and CMU validation, one window per sequence:
    every method's numbers finite, Fill Gap closer than Blender's Bezier and Linear curves at 5
    and 15 frames (measured 26-40% closer with 8 windows), the real motion's own error zero."""
    import math
    if not os.path.isdir(os.path.join(SHARED_DATA, "h3.6m")):
        skip_without_data(f"no Human3.6M data at {SHARED_DATA}")
    out = tmp_path / "inbetween.json"
    r = subprocess.run([os.path.join(ROOT, ".venv-bpy50", "bin", "python"), "-m", "bench.inbetween", "--sets", "s11",
                        "cmu", "--windows", "1", "--json", str(out)], cwd=str(tmp_path), env=module_env(str(tmp_path)),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and out.is_file(), r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(out.read_text())
    for name in ("s11", "cmu"):
        for gap, row in res[name].items():
            assert all(math.isfinite(x) for v in row.values() for x in v), (name, gap, row)
            assert row["Real motion"][0] == 0.0, row
        for gap in ("5", "15"):
            row = res[name][gap]
            assert row["Fill Gap"][0] < min(row["Blender Bezier"][0], row["Blender Linear"][0]), (name, gap, row)
