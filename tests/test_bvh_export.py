"""BVH files as Blender's own exporter writes them (Z up, position channels on every bone not
connected to its parent) read as the motion they hold (found by a researcher's trial: refused)."""
import os
import subprocess

import numpy as np
import pytest

from model import bvh
from pvred_blender.core import skeletons
from pvred_blender.core.errors import PVREDError
from tests.paths import ROOT

SAMPLE_BVH = os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.bvh")
BPY50 = os.path.join(ROOT, ".venv-bpy50", "bin", "python")
EXPORT = """import sys, bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath=sys.argv[1], update_scene_fps=True, update_scene_duration=True)
bpy.ops.export_anim.bvh(filepath=sys.argv[2], frame_start=1, frame_end=120)
"""

pytestmark = pytest.mark.blender  # every test reads a file the bpy 5.0 module exports


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    if not os.path.isfile(BPY50):
        pytest.skip("no bpy 5.0 module (bash scripts/setup_blender.sh)")
    out = str(tmp_path_factory.mktemp("bvh") / "exported.bvh")
    subprocess.run([BPY50, "-c", EXPORT, SAMPLE_BVH, out], check=True, capture_output=True, timeout=300)
    return out


def root_relative(skel, clip):
    P = skeletons.forward_kinematics(skel, clip[:, 3:].reshape(len(clip), skel.n_joints, 3))
    return P - P[:, :1]


def test_a_file_blender_exported_reads_as_the_motion_it_was_made_from(exported):
    text = open(exported).read()
    assert "OFFSET 2.597200 -0.000001 -7.135759" in text  # Blender's Z-up axes, not the file's Y-up
    assert text.count("CHANNELS 6") > 1  # position channels on bones other than the root
    original, clip, fps = bvh.read_bvh(SAMPLE_BVH)
    skel, again, fps_again = bvh.read_bvh(exported)
    assert skel.joint_names == original.joint_names and fps_again == fps
    assert skel.units_to_meters == pytest.approx(original.units_to_meters, rel=1e-5)
    np.testing.assert_allclose(again[:, :3], clip[:120, :3], atol=1e-4)  # the root's path, turned back to Y up
    np.testing.assert_allclose(root_relative(skel, again), root_relative(original, clip[:120]), atol=1e-4)


def test_a_bone_that_moves_by_its_position_channels_is_refused_in_one_line(exported, tmp_path):
    lines = open(exported).read().splitlines()
    motion = lines.index("MOTION")
    for f in range(motion + 3, len(lines)):  # LHipJoint's Xposition: the 7th column (after the root's 6)
        values = lines[f].split()
        values[6] = f"{float(values[6]) + 0.1 * (f % 7):.6f}"
        lines[f] = " ".join(values)
    moving = tmp_path / "moving.bvh"
    moving.write_text("\n".join(lines) + "\n")
    with pytest.raises(PVREDError, match="joint LHipJoint moves by its position channels"):
        bvh.read_bvh(str(moving))
