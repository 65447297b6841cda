"""Paths the tests share, and what a missing data folder means. No pytest or bpy at import: the
Blender suites (tests/blender/) import it too.

PVRED_DATA: the data folder (default ../shared/data beside the repository).
PVRED_REQUIRE_DATA=1 (CI sets it, .ci/run): a test that needs that folder, or a file in it, fails
instead of skipping when it is missing.
"""
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED_DATA = os.environ.get("PVRED_DATA", os.path.join(ROOT, "..", "shared", "data"))
SAMPLE_CLIP = os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz")
REQUIRE_DATA = "PVRED_REQUIRE_DATA"


def data_required():
    """Whether missing data fails the test (PVRED_REQUIRE_DATA set, not 0) rather than skipping it."""
    return os.environ.get(REQUIRE_DATA, "") not in ("", "0")


def missing_data_message(message):
    """The one line a test fails with where data is required: what is missing, and why it fails."""
    return f"{message} ({REQUIRE_DATA} is set: missing data is a failure)"


def skip_without_data(message):
    """In a pytest test or fixture: skip for missing data, or fail in one line where it is required."""
    import pytest
    if data_required():
        pytest.fail(missing_data_message(message), pytrace=False)
    pytest.skip(message)
