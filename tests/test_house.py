"""The house rules the code is kept to (issue 27): short modules and functions in the extension
and the trainer, bpy.context read only where a call enters, sys.path edited only by scripts that
Blender runs with --python, and README and BENCHMARKS short enough to read."""
import ast
import glob
import os

import pytest

from tests.paths import ROOT

PACKAGES = ("pvred_blender", "model")
MAX_MODULE_LINES = {"pvred_blender/api.py": 300}
MAX_LINES = 400            # any other file of pvred_blender/
MAX_FUNCTION_LINES = 60    # any function of pvred_blender/ or model/
# where a call enters from Blender or a script: the only readers of bpy.context
ENTRY_MODULES = {"pvred_blender/api.py", "pvred_blender/operators.py", "pvred_blender/ui.py",
                 "pvred_blender/preview.py", "pvred_blender/__init__.py"}
# scripts Blender runs with --python (they must find the checkout themselves)
BLENDER_SCRIPTS = {"tests/blender/suite.py", "tests/blender/rig_suite.py", "tests/blender/ux_suite.py",
                   "tests/blender/fill_suite.py",
                   "tests/blender/undo_check.py", "tests/blender/modal_check.py", "tests/blender/install_check.py",
                   "bench/blender_bench.py",
                   "demo/sample_scene.py", "docs/screenshots.py"}


def _python_files(*folders):
    for folder in folders:
        for path in sorted(glob.glob(os.path.join(ROOT, folder, "**", "*.py"), recursive=True)):
            yield os.path.relpath(path, ROOT), open(path, encoding="utf-8").read()


def test_modules_and_functions_are_short():
    too_long = []
    for rel, text in _python_files(*PACKAGES):
        limit = MAX_MODULE_LINES.get(rel, MAX_LINES)
        if rel.startswith("pvred_blender/") and text.count("\n") > limit:
            too_long.append(f"{rel}: {text.count(chr(10))} lines (at most {limit})")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    too_long.append(f"{rel}: {node.name} has {n} lines (at most {MAX_FUNCTION_LINES})")
    assert not too_long, too_long


def test_bpy_context_is_read_only_where_a_call_enters():
    readers = [rel for rel, text in _python_files("pvred_blender") if "bpy.context" in text]
    assert set(readers) <= ENTRY_MODULES, sorted(set(readers) - ENTRY_MODULES)


def test_sys_path_is_edited_only_by_scripts_blender_runs():
    editors = [rel for rel, text in _python_files("pvred_blender", "model", "tests", "bench", "experiments", "demo",
                                                  "docs", "scripts")
               if any(f"sys.path.{verb}(" in text for verb in ("insert", "append")) and rel != "tests/test_house.py"]
    assert set(editors) <= BLENDER_SCRIPTS, sorted(set(editors) - BLENDER_SCRIPTS)


@pytest.mark.parametrize("name, limit", [("README.md", 250), ("BENCHMARKS.md", 400)])
def test_the_documents_stay_short(name, limit):
    n = open(os.path.join(ROOT, name), encoding="utf-8").read().count("\n")
    assert n <= limit, (name, n)
