"""One guarded reader for every file the project reads: scenes, results, sweep grids, task
records, SVG maps.

Every file goes through ``read_bytes`` (or ``read_text``): the path is resolved (symlinks
followed) and the target must be a regular file (no FIFO, device, socket or folder), no larger
than the caller's cap, checked before reading and again while reading (a file that grows is
cut off at the cap plus one byte). The file is opened without blocking (a FIFO swapped in
between the check and the open is refused, never waited on). YAML goes through ``load_yaml``:
the nesting is bounded on the event stream before anything is composed (the composer recurses
per level), the nodes are counted with aliases expanded (an alias bomb stops at the cap), and
duplicate mapping keys are refused, naming the field. JSON goes through ``load_json``: bounded
nesting and strict syntax.

Errors are ``ReadError`` (a ValueError) with the file as ``source``, the offending field as
``field`` where there is one, and a one-line message; each front end turns it into its own
error (SceneError, SweepError, NamosimError) and the command line into exit code 2.
"""

import json
import math
import os
import stat
from pathlib import Path
from typing import Any

import yaml

#: Deepest nesting of YAML collections accepted (a scene needs 7: obstacles, an obstacle, its
#: geometry, a shape, its vertices, a vertex; a grid 5).
MAX_YAML_DEPTH = 32
#: Largest number of YAML nodes accepted once aliases are expanded (guards against alias bombs;
#: a scene of 10,000 four-vertex obstacles has about 250,000).
MAX_YAML_NODES = 500_000
#: Deepest nesting of JSON arrays and objects accepted (a result needs 4, a task record 2).
MAX_JSON_DEPTH = 64
#: Longest YAML scalar accepted, in characters: 4096 is Linux's PATH_MAX, the longest file name a
#: grid can name; names and numbers are far shorter. It also keeps every integer under Python's
#: 4,300-digit conversion limit (a longer one is a ValueError inside the constructor), and a name
#: of megabytes out of plot titles and tables.
MAX_SCALAR_CHARS = 4096


class FieldError(ValueError):
    """An error that names where it is: "source: field: reason" (either part may be absent),
    each part kept as an attribute for callers that rephrase it."""

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None):
        self.source = source
        self.field = field
        self.reason = message
        where = ": ".join(p for p in (source, field) if p)
        super().__init__(f"{where}: {message}" if where else message)


class ReadError(FieldError):
    """A file that cannot be read as what it should be; the message names the file and field."""


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def read_bytes(path: str | Path, *, max_bytes: int, source: str | None = None) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``.

    Args:
        path: the file; a symlink is followed and its target checked.
        max_bytes: the largest size accepted, in bytes.
        source: the name used in errors (default: the path as given).

    Raises:
        ReadError: the file does not exist or cannot be opened, is not a regular file (a FIFO,
            a device, a socket, a folder), or is larger than ``max_bytes``.
    """
    source = str(path) if source is None else source
    try:
        target = Path(os.path.realpath(path))
        info = os.stat(target)
    except (OSError, ValueError) as e:
        raise ReadError(f"cannot read: {getattr(e, 'strerror', None) or e}",
                        source=source) from None
    if not stat.S_ISREG(info.st_mode):
        via = f" (a link to {target})" if str(target) != os.path.abspath(path) else ""
        raise ReadError(f"not a file: {_kind(info.st_mode)}{via} (only regular files are read)",
                        source=source)
    if info.st_size > max_bytes:
        raise ReadError(f"larger than {max_bytes} bytes ({info.st_size})", source=source)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(target, flags)
    except OSError as e:
        raise ReadError(f"cannot read: {e.strerror}", source=source) from None
    try:
        with os.fdopen(fd, "rb") as f:
            mode = os.fstat(f.fileno()).st_mode
            if not stat.S_ISREG(mode):  # replaced between the check and the open
                raise ReadError(f"not a file: {_kind(mode)} (only regular files are read)",
                                source=source)
            data = f.read(max_bytes + 1)
    except OSError as e:
        raise ReadError(f"cannot read: {e.strerror}", source=source) from None
    if len(data) > max_bytes:
        raise ReadError(f"larger than {max_bytes} bytes", source=source)
    return data


def decode_text(data: bytes, *, source: str) -> str:
    """UTF-8 text without NUL bytes (a byte-order mark is dropped).

    Raises:
        ReadError: the bytes are not UTF-8 (UTF-16 included) or hold a NUL byte.
    """
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise ReadError("not a UTF-8 text file (it is UTF-16; save it as UTF-8)", source=source)
    if b"\x00" in data:
        raise ReadError("not a text file (contains NUL bytes)", source=source)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ReadError("not a UTF-8 text file", source=source) from None


def read_text(path: str | Path, *, max_bytes: int, source: str | None = None) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes`` (see ``read_bytes``)."""
    source = str(path) if source is None else source
    return decode_text(read_bytes(path, max_bytes=max_bytes, source=source), source=source)


# ------------------------------------------------------------------------------------------------
# YAML
# ------------------------------------------------------------------------------------------------


def yaml_error(e: yaml.YAMLError, source: str) -> ReadError:
    """A YAML parser error as one line with its line and column."""
    mark = getattr(e, "problem_mark", None)
    where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
    problem = getattr(e, "problem", None) or str(e).splitlines()[0]
    return ReadError(f"not valid YAML{where}: {problem}", source=source)


def check_yaml_depth(text: str, *, source: str, loader: type = yaml.SafeLoader,
                     max_depth: int = MAX_YAML_DEPTH) -> None:
    """Refuse collections nested deeper than ``max_depth`` before composing (the composer
    recurses per level; the event parser does not)."""
    depth = 0
    for event in yaml.parse(text, Loader=loader):
        if isinstance(event, yaml.CollectionStartEvent):
            depth += 1
            if depth > max_depth:
                line = event.start_mark.line + 1
                raise ReadError(f"collections nested more than {max_depth} deep (line {line})",
                                source=source)
        elif isinstance(event, yaml.CollectionEndEvent):
            depth -= 1


def _not_unicode(text: str) -> bool:
    """Whether ``text`` holds a lone surrogate (YAML and JSON escapes such as "\\ud800" give
    one): such a string cannot be written as UTF-8, printed or drawn."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


def walk_yaml_nodes(root: yaml.Node, *, source: str, max_nodes: int = MAX_YAML_NODES,
                    max_depth: int = MAX_YAML_DEPTH,
                    max_scalar_chars: int = MAX_SCALAR_CHARS) -> None:
    """Count nodes with aliases expanded (alias bombs), bound their depth and the length of
    their scalars, refuse lone surrogates and duplicate mapping keys, naming the field."""
    count = 0
    stack: list[tuple[yaml.Node, str, int]] = [(root, "", 0)]
    while stack:
        node, path, depth = stack.pop()
        count += 1
        if count > max_nodes:
            raise ReadError(f"more than {max_nodes} YAML nodes once aliases are expanded",
                            source=source)
        if depth > max_depth:
            raise ReadError(f"nested more than {max_depth} deep once aliases are expanded",
                            source=source, field=path or None)
        if isinstance(node, yaml.ScalarNode):
            line = node.start_mark.line + 1
            if len(node.value) > max_scalar_chars:
                raise ReadError(f"a value of {len(node.value)} characters, more than "
                                f"{max_scalar_chars} (line {line})", source=source,
                                field=path or None)
            if _not_unicode(node.value):
                raise ReadError(f"a string that is not Unicode text (a lone surrogate escape, "
                                f"line {line})", source=source, field=path or None)
        elif isinstance(node, yaml.MappingNode):
            seen: set[str] = set()
            for key, value in node.value:
                name = key.value if isinstance(key, yaml.ScalarNode) else "?"
                sub = f"{path}.{name}" if path else str(name)
                if isinstance(key, yaml.ScalarNode):
                    if name in seen:
                        raise ReadError(f"duplicate key {name!r} (line {key.start_mark.line + 1})",
                                        source=source, field=sub)
                    seen.add(name)
                stack.append((key, sub, depth + 1))
                stack.append((value, sub, depth + 1))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend((v, f"{path}[{i}]", depth + 1) for i, v in enumerate(node.value))


def load_yaml(text: str, *, source: str, loader: type = yaml.SafeLoader,
              max_nodes: int = MAX_YAML_NODES, max_depth: int = MAX_YAML_DEPTH,
              empty_ok: bool = False) -> Any:
    """Parse one YAML document under the nesting, node and duplicate-key guards.

    Args:
        text: the document.
        source: the file's name for errors.
        loader: a SafeLoader subclass (its tags and scalar resolvers).
        max_nodes, max_depth: the caps, with aliases expanded.
        empty_ok: an empty document is None instead of an error.

    Raises:
        ReadError: not one valid YAML document, or past a cap; the message names line or field.
    """
    reader = None
    try:
        reader = loader(text)  # the reader refuses control characters at once
        check_yaml_depth(text, source=source, loader=loader, max_depth=max_depth)
        node = reader.get_single_node()
        if node is None:
            if empty_ok:
                return None
            raise ReadError("the file is empty", source=source)
        walk_yaml_nodes(node, source=source, max_nodes=max_nodes, max_depth=max_depth)
        return reader.construct_document(node)  # the composed nodes: no second parse
    except yaml.YAMLError as e:
        raise yaml_error(e, source) from None
    except (ValueError, OverflowError) as e:  # a constructor's own error (ReadError passes)
        if isinstance(e, ReadError):
            raise
        raise ReadError(f"not valid YAML: {str(e).splitlines()[0]}", source=source) from None
    except RecursionError:
        raise ReadError("nested too deeply", source=source) from None
    finally:
        if reader is not None:
            reader.dispose()


# ------------------------------------------------------------------------------------------------
# JSON
# ------------------------------------------------------------------------------------------------


def check_json_depth(data: Any, *, max_depth: int = MAX_JSON_DEPTH) -> None:
    """Refuse JSON data nested deeper than ``max_depth``, and strings (keys included) that are
    not Unicode text (a lone surrogate escape), iteratively: no recursion."""
    stack = [(data, 1)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, str) and _not_unicode(value):
            raise ValueError(f"a string that is not Unicode text (a lone surrogate escape): "
                             f"{value[:40]!r}")
        if isinstance(value, dict) and any(_not_unicode(k) for k in value):
            raise ValueError("a key that is not Unicode text (a lone surrogate escape)")
        if isinstance(value, dict | list):
            if depth > max_depth:
                raise ValueError(f"JSON nested more than {max_depth} deep")
            items = value.values() if isinstance(value, dict) else value
            stack.extend((v, depth + 1) for v in items)


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not JSON")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """An object's members, refusing a key given twice (JSON leaves it open which one counts;
    Python's reader keeps the last, so an edit could hide behind the value a reader sees)."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def load_json(data: bytes | str, *, source: str, max_depth: int = MAX_JSON_DEPTH,
              allow_nan: bool = True) -> Any:
    """Parse JSON text under the nesting guard.

    Args:
        data: UTF-8 bytes or text.
        source: the file's name for errors.
        max_depth: the deepest nesting accepted.
        allow_nan: accept NaN and Infinity (Python's json writes them for non-finite floats).

    Raises:
        ReadError: not UTF-8, not JSON, or nested too deeply.
    """
    text = decode_text(data, source=source) if isinstance(data, bytes) else data
    try:
        value = json.loads(text, object_pairs_hook=_unique_keys,
                           **({} if allow_nan else {"parse_constant": _no_constant}))
    except RecursionError:
        raise ReadError(f"JSON nested more than {max_depth} deep", source=source) from None
    except ValueError as e:
        raise ReadError(f"not valid JSON: {str(e).splitlines()[0]}", source=source) from None
    try:
        check_json_depth(value, max_depth=max_depth)
    except ValueError as e:
        raise ReadError(str(e), source=source) from None
    return value


def read_json(path: str | Path, *, max_bytes: int, source: str | None = None,
              max_depth: int = MAX_JSON_DEPTH) -> Any:
    """A JSON file through ``read_bytes`` and ``load_json``."""
    source = str(path) if source is None else source
    return load_json(read_bytes(path, max_bytes=max_bytes, source=source), source=source,
                     max_depth=max_depth)


def finite_number(value: Any) -> bool:
    """Whether ``value`` is an int or float (not a bool) and finite."""
    return (isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value))


__all__ = [
    "MAX_JSON_DEPTH",
    "MAX_SCALAR_CHARS",
    "MAX_YAML_DEPTH",
    "MAX_YAML_NODES",
    "ReadError",
    "check_json_depth",
    "check_yaml_depth",
    "decode_text",
    "finite_number",
    "load_json",
    "load_yaml",
    "read_bytes",
    "read_json",
    "read_text",
    "walk_yaml_nodes",
    "yaml_error",
]
