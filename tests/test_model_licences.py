"""Every bundled model file says what it was trained on and the licence that follows
(meta["data"], meta["licence"]); the trainer and model.export write both."""
import os

import numpy as np
import pytest

from model.export import data_names
from pvred_blender.core import modelfile
from pvred_blender.core.errors import PVREDError
from pvred_blender.core.modelfile import LICENCE_CMU, LICENCE_RESEARCH, LICENCE_UNKNOWN, licence_for, load_model
from tests.paths import ROOT

MODELS = os.path.join(ROOT, "pvred_blender", "models")
BUNDLED = sorted(f[:-4] for f in os.listdir(MODELS) if f.endswith(".npz"))


@pytest.mark.parametrize("name", BUNDLED)
def test_every_bundled_model_states_its_data_and_licence(name):
    """Prediction models and in-between networks (gap_*) alike."""
    from pvred_blender.core.inbetween import load_gap_model
    meta = (load_gap_model if name.startswith("gap_") else load_model)(os.path.join(MODELS, name + ".npz")).meta
    assert meta["data"] and all(isinstance(d, str) for d in meta["data"]), meta.get("data")
    assert meta["licence"] == licence_for(meta["data"]), (name, meta["data"], meta["licence"])


def test_the_licence_follows_from_the_data():
    assert licence_for(["cmu"]) == licence_for(["cmu", "train_extra"]) == LICENCE_CMU
    assert licence_for(["cmu", "h36m_train_as_cmu"]) == licence_for(["h36m"]) == LICENCE_RESEARCH
    assert licence_for(["bvh:my_takes"]) == LICENCE_UNKNOWN


def test_a_trained_model_names_its_init_data_set_and_extra_files():
    assert data_names("cmu", "runs/a/extra_as_cmu.npz,b.npz", None, ["cmu"]) == ["cmu", "extra_as_cmu", "b"]
    assert data_names("bvh", None, "/x/my_takes/", ()) == ["bvh:my_takes"]
    assert data_names("h36m") == ["h36m"]


def test_bad_data_or_licence_fields_are_refused_in_one_line(tmp_path):
    mf = load_model(os.path.join(MODELS, "cmu.npz"))
    weights = {k: np.asarray(v) for k, v in mf.weights.items()}
    for field, value in (("data", "cmu"), ("data", []), ("data", [3]), ("licence", 7), ("licence", "x" * 301)):
        with pytest.raises(PVREDError, match=f"metadata {field} must be") as err:
            modelfile.save_model(tmp_path / "bad.npz", weights, dict(mf.meta, **{field: value}))
        assert "\n" not in str(err.value)
    assert not (tmp_path / "bad.npz").exists()
