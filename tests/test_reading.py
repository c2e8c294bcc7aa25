"""The guarded reader every file goes through (``mdmp_drake.reading``): regular files only, size
caps, YAML nesting and alias caps, bounded JSON, one-line errors naming the file."""

import os
import stat
from pathlib import Path

import pytest

import mdmp_drake.reading as mut
from mdmp_drake.loader import load_scene
from mdmp_drake.result import Result, write_atomic
from mdmp_drake.scene import SceneError

#: An alias bomb of nine levels of ten: 10**9 nodes once expanded, 300 bytes of text.
ALIAS_BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
    for p, c in zip("abcdefgh", "bcdefghi", strict=True))


@pytest.fixture
def fifo(tmp_path) -> Path:
    path = tmp_path / "pipe.yaml"
    os.mkfifo(path)
    return path


def test_regular_file_is_read(tmp_path):
    path = tmp_path / "a.txt"
    path.write_text("héllo\n", encoding="utf-8")
    assert mut.read_text(path, max_bytes=100) == "héllo\n"
    link = tmp_path / "link.txt"
    link.symlink_to(path)
    assert mut.read_bytes(link, max_bytes=100) == path.read_bytes()


@pytest.mark.parametrize("what", ["fifo", "dev_zero", "link_to_dev_zero", "folder", "missing"])
def test_special_files_are_refused(tmp_path, fifo, what):
    path = {"fifo": fifo, "dev_zero": Path("/dev/zero"), "folder": tmp_path,
            "missing": tmp_path / "nope.yaml", "link_to_dev_zero": tmp_path / "z.yaml"}[what]
    if what == "link_to_dev_zero":
        path.symlink_to("/dev/zero")
    with pytest.raises(mut.ReadError) as info:
        mut.read_bytes(path, max_bytes=1000)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    expected = {"fifo": "a FIFO", "dev_zero": "a character device", "folder": "a folder",
                "missing": "No such file", "link_to_dev_zero": "a link to /dev/zero"}[what]
    assert expected in str(info.value)


def test_size_cap(tmp_path):
    path = tmp_path / "big.txt"
    path.write_bytes(b"x" * 1001)
    with pytest.raises(mut.ReadError, match="larger than 1000 bytes"):
        mut.read_bytes(path, max_bytes=1000)
    assert len(mut.read_bytes(path, max_bytes=1001)) == 1001


@pytest.mark.parametrize(("data", "message"), [
    ("name: x\n".encode("utf-16"), "UTF-16"),
    (b"name: \x00x\n", "NUL"),
    (b"name: \xff\xfex\n", "not a UTF-8"),
])
def test_text_must_be_utf8(tmp_path, data, message):
    path = tmp_path / "t.yaml"
    path.write_bytes(data)
    with pytest.raises(mut.ReadError, match=message):
        mut.read_text(path, max_bytes=1000)


@pytest.mark.parametrize(("text", "message"), [
    ("[" * 5000 + "]" * 5000, "nested more than"),
    ("a: {b: 1, b: 2}\n", "duplicate key 'b'"),
    (ALIAS_BOMB, "YAML nodes once aliases are expanded"),
    ("a: [1, 2\n", r"not valid YAML \(line 2"),
    ("", "empty"),
])
def test_yaml_guards(text, message):
    with pytest.raises(mut.ReadError, match=message) as info:
        mut.load_yaml(text, source="g.yaml")
    assert str(info.value).startswith("g.yaml")


@pytest.mark.parametrize(("text", "field", "message"), [
    # 5,000 digits: past Python's 4,300-digit limit, a ValueError inside PyYAML's constructor.
    ("limits:\n  time_s: " + "9" * 5000 + "\n", "limits.time_s", "5000 characters"),
    ("name: " + "a" * (mut.MAX_SCALAR_CHARS + 1) + "\n", "name", "more than 4096"),
    ('name: "\\ud800"\n', "name", "not Unicode text"),
    ('obstacles:\n  - {name: "a\\udfff"}\n', "obstacles[0].name", "not Unicode text"),
])
def test_yaml_scalars_are_bounded_text(text, field, message):
    with pytest.raises(mut.ReadError, match=message) as info:
        mut.load_yaml(text, source="s.yaml")
    assert info.value.field == field
    assert str(info.value).startswith(f"s.yaml: {field}: ")
    assert "\n" not in str(info.value)


def test_scene_with_a_huge_integer_is_refused_by_name(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text("name: x\nrefinement: {seed: " + "9" * 5000 + "}\n")
    with pytest.raises(SceneError, match=r"refinement\.seed: a value of 5000 characters"):
        load_scene(path)


def test_yaml_duplicate_key_names_the_field():
    with pytest.raises(mut.ReadError) as info:
        mut.load_yaml("grid:\n  x: [1]\n  x: [2]\n", source="g.yaml")
    assert info.value.field == "grid.x"


@pytest.mark.parametrize(("text", "message"), [
    ("[" * 100_000 + "]" * 100_000, "nested more than"),
    ("[" * 65 + "]" * 65, "nested more than 64"),
    ('{"a": 1', "not valid JSON"),
    ('{"status": "failed", "status": "feasible"}', "duplicate key 'status'"),
    ('{"message": "\\ud800"}', "not Unicode text"),
    ('{"\\udc00": 1}', "key that is not Unicode text"),
    ("9" * 5000, "not valid JSON"),
])
def test_json_guards(text, message):
    with pytest.raises(mut.ReadError, match=message):
        mut.load_json(text, source="r.json")


def test_json_constants_can_be_refused():
    assert mut.load_json("[NaN]", source="r.json")[0] != 0
    with pytest.raises(mut.ReadError, match="NaN is not JSON"):
        mut.load_json("[NaN]", source="r.json", allow_nan=False)


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_write_atomic_never_replaces_a_special_file(tmp_path, kind):
    path = tmp_path / "out.yaml"
    if kind == "fifo":
        os.mkfifo(path)
    else:
        try:
            os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(1, 3))  # a /dev/null of our own
        except PermissionError:
            pytest.skip("making a device node needs root")
    before = os.lstat(path).st_mode
    with pytest.raises(OSError, match="not a regular file"):
        write_atomic(path, "name: x\n")
    assert os.lstat(path).st_mode == before
    assert [p.name for p in tmp_path.iterdir()] == ["out.yaml"]  # no temporary file left
    link = tmp_path / "link.yaml"
    link.symlink_to(path)
    write_atomic(link, "name: x\n")  # a link is itself replaced, its target left alone
    assert link.read_text() == "name: x\n" and os.lstat(path).st_mode == before


def test_scene_and_result_readers_use_it(tmp_path, fifo):
    link = tmp_path / "zero.yaml"
    link.symlink_to("/dev/zero")
    for path in (fifo, link):
        with pytest.raises(SceneError, match="only regular files"):
            load_scene(path)
        with pytest.raises(ValueError, match="only regular files"):
            Result.load(path)
    utf16 = tmp_path / "u.yaml"
    utf16.write_bytes("name: x\n".encode("utf-16"))
    with pytest.raises(SceneError, match="UTF-16"):
        load_scene(utf16)
