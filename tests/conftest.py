import os

import numpy as np
import pytest

from tests.paths import SAMPLE_CLIP, SHARED_DATA, skip_without_data


@pytest.fixture(scope="session")
def shared_data():
    """The project's data folder (../shared/data, or $PVRED_DATA); tests that need it say so by name.
    Skips without it, fails with PVRED_REQUIRE_DATA=1 (CI)."""
    if not os.path.isdir(os.path.join(SHARED_DATA, "h3.6m")):
        skip_without_data(f"no data folder at {SHARED_DATA} (no h3.6m in it)")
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
