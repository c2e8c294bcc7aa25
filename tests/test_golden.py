"""The golden test: every bundled scene and clutter35, solved by default, give the stored status,
sum y, sum d (sampling, polish, final) and moved (``tests/data/golden.json``, written by
``python benchmarks/golden.py --write``). A change meant to keep results (a refactor, a speed-up,
a new check that rejects nothing valid) must pass it unchanged; a change meant to improve results
rewrites the file in the same commit and says so."""

import importlib.util
import json
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "data" / "golden.json"
#: Relative tolerance on the sums: ten significant digits, as stored results are compared
#: across runs on the same kind of machine, where they agree to the bit; the slack covers only
#: the last bits of a BLAS built for another processor.
GOLDEN_RTOL = 1e-10


def _golden_module():
    spec = importlib.util.spec_from_file_location("golden", ROOT / "benchmarks" / "golden.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


mut = _golden_module()
STORED = json.loads(GOLDEN.read_text())


def test_golden_file_covers_every_bundled_scene():
    assert sorted(STORED) == sorted(mut.scene_names())
    for name, row in STORED.items():
        assert set(row) == set(mut.FIELDS), name


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(STORED))
def test_golden_result(name):
    row = mut.golden_row(name)
    want = STORED[name]
    assert (row["status"], row["moved"]) == (want["status"], want["moved"]), name
    for field in ("sum_y", "sum_d_sampling", "sum_d_polish", "sum_d"):
        assert math.isclose(row[field], want[field], rel_tol=GOLDEN_RTOL, abs_tol=0.0), (
            f"{name}.{field}: {row[field]!r} against the golden {want[field]!r}")
