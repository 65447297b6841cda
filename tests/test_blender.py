"""Runs tests/blender/suite.py inside real Blender: Debian's 3.4 executable and the PyPI bpy
4.5 and 5.0 modules (installed by scripts/setup_blender.sh), one process per build, and reports
each check as its own test. User configuration is isolated in a temporary folder."""
import ast
import json
import os
import subprocess

import pytest

from pvred_blender.core import skeletons

from conftest import ROOT, SHARED_DATA
from helpers import random_model_file

SUITE = os.path.join(ROOT, "tests", "blender", "suite.py")
BUILDS = {
    "blender-3.4": ["blender", "-b", "--factory-startup", "--python", SUITE, "--"],
    "bpy-4.5": [os.path.join(ROOT, ".venv-bpy45", "bin", "python"), SUITE],
    "bpy-5.0": [os.path.join(ROOT, ".venv-bpy50", "bin", "python"), SUITE],
}
CHECKS = [n.name for n in ast.parse(open(SUITE).read()).body if isinstance(n, ast.FunctionDef) and n.name.startswith("check_")]


def blender_env(tmp):
    env = dict(os.environ)
    env.update(BLENDER_USER_RESOURCES=os.path.join(tmp, "resources"), BLENDER_USER_CONFIG=os.path.join(tmp, "config"),
               BLENDER_USER_SCRIPTS=os.path.join(tmp, "scripts"), PVRED_TEST_TMP=tmp)
    return env


@pytest.fixture(scope="session")
def blender_inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("blender_inputs")
    random_model_file(d / "cmu.npz", skeletons.CMU, hidden=64, out_scale=0.1, seed=1)
    random_model_file(d / "h36m.npz", skeletons.H36M, hidden=64, out_scale=0.1, seed=2)
    clip = os.path.join(SHARED_DATA, "h3.6m", "dataset", "S11", "walking_1.txt.gz")
    return {"PVRED_TEST_CMU_MODEL": str(d / "cmu.npz"), "PVRED_TEST_H36M_MODEL": str(d / "h36m.npz"),
            "PVRED_TEST_H36M_CLIP": clip if os.path.isfile(clip) else ""}


_results = {}


def run_suite(build, inputs, tmp):
    if build not in _results:
        cmd = BUILDS[build]
        exe = cmd[0]
        if not (os.path.isfile(exe) or subprocess.run(["which", exe], capture_output=True).returncode == 0):
            pytest.fail(f"{build} is not installed: run bash scripts/setup_blender.sh")
        out = os.path.join(tmp, f"{build}.json")
        env = blender_env(tmp) | inputs
        r = subprocess.run(cmd + [out], env=env, capture_output=True, text=True, timeout=900, cwd=tmp)
        if not os.path.isfile(out):
            pytest.fail(f"{build} wrote no results (exit {r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
        with open(out) as f:
            _results[build] = json.load(f)
    return _results[build]


@pytest.mark.parametrize("check", CHECKS)
@pytest.mark.parametrize("build", list(BUILDS))
def test_in_blender(build, check, blender_inputs, tmp_path_factory):
    tmp = str(tmp_path_factory.getbasetemp() / f"blender_{build}")
    os.makedirs(tmp, exist_ok=True)
    res = run_suite(build, blender_inputs, tmp)
    outcome = res["results"][check]
    if outcome.startswith("skip:"):
        pytest.skip(outcome)
    assert outcome == "ok", f"{build} ({res['version']}):\n{outcome}"
