"""Model files a user can pick, broken in their zip container or metadata text: each is refused
in one line of at most 200 characters naming the file, within 2 s, with no warning printed."""
import os
import time
import warnings

import pytest

from pvred_blender.core import clips, skeletons
from pvred_blender.core.errors import PVREDError
from pvred_blender.core.modelfile import load_model
from tests.helpers import random_model_file
from tests.model_file_cases import CASES, cases
from tests.paths import SAMPLE_CLIP


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    path = tmp_path_factory.mktemp("good") / "good.npz"
    sample = clips.read_clip(SAMPLE_CLIP, skeletons.CMU.n_columns)
    random_model_file(path, skeletons.CMU, hidden=16, mask=sample[:, 3:].std(0) >= 1e-4)
    return path


def test_every_broken_container_is_refused_in_one_short_line_quickly(good, tmp_path):
    seen = set()
    for case, path, expected in cases(good, tmp_path):
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a RuntimeWarning printed to the user fails the case
            with pytest.raises(PVREDError) as err:
                load_model(path)
        seconds = time.perf_counter() - start
        message = str(err.value)
        assert seconds < 2.0, (case, seconds)
        assert "\n" not in message and len(message) <= 200, (case, len(message), message)
        assert os.path.basename(path) in message, (case, message)
        assert expected in message, (case, message)
        seen.add(case)
    assert len(seen) == CASES


def test_the_good_file_still_loads(good):
    assert load_model(good).meta["hidden_size"] == 16
