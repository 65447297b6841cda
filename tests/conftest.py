import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
SHARED_DATA = os.environ.get("PVRED_DATA", os.path.join(ROOT, "..", "shared", "data"))
SAMPLE_CLIP = os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz")


@pytest.fixture(scope="session")
def shared_data():
    """The project's data folder (../shared/data); tests that need it say so by name."""
    if not os.path.isdir(os.path.join(SHARED_DATA, "h3.6m")):
        pytest.skip(f"no data folder at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session")
def cmu_clip():
    from pvred_blender.core import clips
    return clips.read_clip(SAMPLE_CLIP, 117)


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory):
    os.environ["PVRED_CACHE"] = str(tmp_path_factory.mktemp("cache"))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
