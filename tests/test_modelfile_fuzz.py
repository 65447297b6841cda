"""Corrupted model files (tests/fuzz_model_files.py, in its own process so its peak memory is its
own): every case ends in a one-line PVREDError or a model that predicts finite values."""
import json
import subprocess
import sys

from pvred_blender.core import clips, skeletons
from tests.helpers import random_model_file
from tests.paths import ROOT, SAMPLE_CLIP


def test_corrupted_model_files_are_refused_in_one_line_within_500_mb(tmp_path):
    good = tmp_path / "good.npz"
    sample = clips.read_clip(SAMPLE_CLIP, skeletons.CMU.n_columns)
    random_model_file(good, skeletons.CMU, hidden=32, mask=sample[:, 3:].std(0) >= 1e-4)
    work = tmp_path / "cases"
    work.mkdir()
    out = tmp_path / "fuzz.json"
    r = subprocess.run([sys.executable, "-m", "tests.fuzz_model_files", str(good), str(work), str(out)],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    result = json.loads(out.read_text())
    outcomes = result["outcomes"]
    assert result["cases"] >= 200, result["cases"]
    crashes = {k: v for k, v in outcomes.items() if not (v == "ok" or v.startswith("refused: "))}
    assert not crashes, crashes
    assert result["peak_rss_mb"] < 500, result["peak_rss_mb"]
    expected = {
        "a 300 MB member": "claims 300 MB, more than a model file holds",
        "a member claiming 4 GB": "claims 4096 MB",
        "a .npy renamed .npz": "not a zip archive",
        "meta fps = 0": "metadata fps must be a number from 1 to 1000, got 0",
        "meta hidden_size = 'abc'": "metadata hidden_size must be a whole number",
        "meta observed_length = 'abc'": "metadata observed_length must be a whole number",
        "skeleton units_to_meters = 0": "units_to_meters must be a finite number",
        "velocity_out.bias huge values": "non-finite prediction",
        "extra member": "unexpected member 'junk'",
        "metadata not JSON": "metadata is not valid JSON",
    }
    for case, message in expected.items():
        assert message in outcomes[case], (case, outcomes[case])
    # the few accepted ones are harmless: recorded-only fields, names, a valid fps, saturating weights
    accepted = {k for k, v in outcomes.items() if v == "ok"}
    assert accepted <= {"meta dropout = 0", "meta fps = 1.5", "meta name = 'abc'", "meta training = {}",
                        "meta validation = {}", "skeleton name = 'abc'", "skeleton units_to_meters = 1.5",
                        "cell.input_weights.bias huge values", "cell.gate_weights.weight huge values",
                        "cell.candidate_weights.weight huge values"}, accepted
