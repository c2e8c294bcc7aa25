"""benchmarks/reproduce.py rewrites only its generated blocks of REPRODUCTION.md."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def reproduce():
    spec = importlib.util.spec_from_file_location("reproduce", ROOT / "benchmarks" / "reproduce.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


HAND = "## Notes\n\nWritten by hand.\n"


def test_the_shipped_report_round_trips(reproduce):
    text = (ROOT / "REPRODUCTION.md").read_text(encoding="utf-8")
    pieces = reproduce.split_report(text)
    keys = [k for k, _ in pieces if k]
    assert keys[:3] == ["intro", "summary", "findings"]
    assert "example ias_dct_few" in keys and "findings few-less" in keys
    assert any(k is None and "## Tuned weights" in v for k, v in pieces)
    assert reproduce.merge_report(text, {}) == text


def test_merge_replaces_its_blocks_and_keeps_the_rest(reproduce):
    first = reproduce.merge_report(None, {"intro": "# R", "example a": "## a\n\nold a",
                                          "example b": "## b\n\nold b"})
    text = first + "\n" + HAND
    out = reproduce.merge_report(text, {"example a": "## a\n\nnew a"})
    assert "new a" in out and "old a" not in out and "old b" in out
    assert out.endswith(HAND)
    assert reproduce.merge_report(out, {"example a": "## a\n\nnew a"}) == out


def test_a_new_block_follows_its_group(reproduce):
    text = reproduce.merge_report(None, {"findings": "## F", "findings x": "- x",
                                         "example a": "## a"}) + "\n" + HAND
    out = reproduce.merge_report(text, {"findings y": "- y", "example b": "## b"})
    keys = [k for k, _ in reproduce.split_report(out) if k]
    assert keys == ["findings", "findings x", "findings y", "example a", "example b"]
    assert out.endswith(HAND)


def test_an_unterminated_block_is_an_error(reproduce):
    with pytest.raises(ValueError, match="no end marker"):
        reproduce.split_report(f"{reproduce.BEGIN}intro -->\ntext\n")


def test_the_summary_keeps_the_rows_of_examples_not_run(reproduce):
    old = "\n".join([*reproduce.SUMMARY_HEAD, "| [sofa](#sofa) | old row |",
                      "| [ias](#ias) | stale |"])
    entry = {"example": {"sum_y": None, "sum_d": None, "moved": None, "figure": "(x)"},
             "variants": {"full": {"sum_d": 1.0, "moved": 2, "moved_1mm": 2,
                                   "feasible": True}}}
    rows = reproduce._summary({"ias": entry}, old)[len(reproduce.SUMMARY_HEAD):]
    assert rows[0] == "| [sofa](#sofa) | old row |"  # sofa comes before ias in EXAMPLES
    assert rows[1].startswith("| [ias](#ias) |") and "1.000, 2 (2)" in rows[1]
