"""Input files as data: read with limits, parsed by a restricted YAML loader.

The one reader of the package's YAML input (scenario files, ``--set`` values,
vehicle files). Imports nothing of the package but ``errors``: the scenario
boundary (``savgs_rig.scenario``) and the vehicle files (``savgs_rig.vehicle``)
both read through it, each raising its own :class:`~savgs_rig.errors.InputError`.

Refused, with a message naming the file:

* files that are not regular files (directories, FIFOs, devices: never opened),
  larger than :data:`MAX_FILE_BYTES` (checked before reading), binary, not UTF-8;
* YAML with duplicate keys, nested deeper than :data:`MAX_YAML_DEPTH`, or whose
  aliases expand past :data:`MAX_YAML_NODES` nodes (the "billion laughs");
* integers of more digits than any field takes (kept as a token that fails
  validation with the field's name).

Nothing in a file can make the program run code (``yaml.SafeLoader``).
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml

from savgs_rig.errors import InputError

QUOTE_CHARS = 60             # a value quoted in a message (repr, cut with "...")
MAX_SOURCE_CHARS = 120       # the file name in a message (its tail when longer)
MAX_FILE_BYTES = 256 * 1024  # an input file (the shipped ones are < 6 KiB)
MAX_YAML_NODES = 10_000      # nodes of one document after alias expansion (~60 used)
MAX_YAML_DEPTH = 32          # nesting of one document (4 used)


def quote(value: Any) -> str:
    """repr of a value for a message, cut to QUOTE_CHARS characters."""
    try:
        r = repr(value) if not isinstance(value, (dict, list, tuple)) else _short_repr(value)
    except Exception:  # a value whose repr fails (huge int, ...)
        r = f"<{type(value).__name__}>"
    return r if len(r) <= QUOTE_CHARS else r[: QUOTE_CHARS - 3] + "..."


def _short_repr(value: Any, budget: int = QUOTE_CHARS + 1) -> str:
    """repr of a container without building all of it (aliases may share subtrees)."""
    out: list[str] = []
    size = 0

    def emit(s: str) -> bool:
        nonlocal size
        out.append(s)
        size += len(s)
        return size < budget

    def walk(v, depth) -> bool:
        if depth > MAX_YAML_DEPTH:
            return emit("...")
        if isinstance(v, dict):
            if not emit("{"):
                return False
            for i, (k, x) in enumerate(v.items()):
                if (i and not emit(", ")) or not walk(k, depth + 1) or not emit(": ") \
                        or not walk(x, depth + 1):
                    return False
            return emit("}")
        if isinstance(v, (list, tuple)):
            if not emit("["):
                return False
            for i, x in enumerate(v):
                if (i and not emit(", ")) or not walk(x, depth + 1):
                    return False
            return emit("]")
        r = repr(v) if not isinstance(v, int) or abs(v) < 10**QUOTE_CHARS else "<int>"
        return emit(r[:budget])

    walk(value, 0)
    return "".join(out)


def source_name(source: str | Path) -> str:
    """The file name for a message: its tail when it is long."""
    source = str(source)
    if len(source) > MAX_SOURCE_CHARS:
        return "..." + source[-(MAX_SOURCE_CHARS - 3):]
    return source


_FILE_KINDS = (
    (stat.S_ISDIR, "is a directory, not a {kind}"),
    (stat.S_ISFIFO, "is a FIFO, not a regular file"),
    (stat.S_ISCHR, "is a character device, not a regular file"),
    (stat.S_ISBLK, "is a block device, not a regular file"),
    (stat.S_ISSOCK, "is a socket, not a regular file"),
)


def _kind_error(mode: int, kind: str) -> str | None:
    for test, what in _FILE_KINDS:
        if test(mode):
            return what.format(kind=kind)
    return None if stat.S_ISREG(mode) else "is not a regular file"


def read_text(path: str | Path, *, error: type[InputError], kind: str,
              max_bytes: int = MAX_FILE_BYTES) -> str:
    """Read an input file as text; ``error`` (naming the file) for anything refused.

    ``kind`` names the file in messages ("scenario file", "vehicle file"). Refused: a
    missing file, anything but a regular file (directory, FIFO, device, socket: named
    as such and never opened), a file larger than ``max_bytes`` (default
    :data:`MAX_FILE_BYTES`; its size checked before reading), binary or non-UTF-8
    content.
    """
    src = source_name(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{src}: {kind} not found") from None
    except NotADirectoryError:
        raise error(f"{src}: {kind} not found (a parent is not a directory)") from None
    except (OSError, ValueError) as exc:
        raise error(f"{src}: cannot read the {kind} "
                    f"({getattr(exc, 'strerror', None) or exc})") from None
    what = _kind_error(st.st_mode, kind)
    if what:
        raise error(f"{src}: {what}")
    if st.st_size > max_bytes:
        raise error(f"{src}: {st.st_size} bytes, more than the {max_bytes} a {kind} "
                    f"may have")
    # O_NONBLOCK: should the path be swapped for a FIFO after the stat, opening it
    # does not block; fstat then refuses it.
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise error(f"{src}: cannot read the {kind} ({exc.strerror or exc})") from None
    with os.fdopen(fd, "rb") as f:
        what = _kind_error(os.fstat(fd).st_mode, kind)
        if what:
            raise error(f"{src}: {what}")
        raw = f.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise error(f"{src}: more than the {max_bytes} bytes a {kind} may have")
    if b"\x00" in raw:
        raise error(f"{src}: not a text file (binary content)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{src}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None


class DocumentError(Exception):
    """A YAML document the loader refuses (message without the file)."""


class _Loader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys in a mapping."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # "<<: *base" merges; explicit keys override merged ones
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:
                    continue  # unhashable: SafeConstructor refuses it below
                line = key_node.start_mark.line + 1
                if first is not None:
                    raise DocumentError(f"duplicate key {quote(key)} at line {line} (first at "
                                        f"line {first})")
                seen[key] = line
        return super().construct_mapping(node, deep=deep)


class LongNumber:
    """A YAML integer with more digits than any field takes (parsing it would be slow
    or, past 4300 digits, refused by Python): kept as a token that fails validation
    with the field's name."""

    MAX_CHARS = 400  # a float's largest integer has 309 digits

    def __init__(self, text: str):
        self.chars = len(text)

    def __repr__(self) -> str:
        return f"<integer of {self.chars} characters>"


def _construct_int(loader: _Loader, node):
    text = loader.construct_scalar(node)
    if len(text) > LongNumber.MAX_CHARS:
        return LongNumber(text)
    return yaml.SafeLoader.construct_yaml_int(loader, node)


_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)
# YAML 1.1 (PyYAML) reads 1e-3 and 1e9 as strings (a float needs a dot and an
# exponent sign there); strict fields would refuse them. Read them as YAML 1.2 does.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _expanded_size(node, depth: int, memo: dict[int, int]) -> int:
    """Nodes of ``node`` with every alias expanded; refuses too many or too deep."""
    if depth > MAX_YAML_DEPTH:
        raise DocumentError(f"nested deeper than {MAX_YAML_DEPTH} levels (or an alias "
                            f"that contains itself)")
    known = memo.get(id(node))
    if known is not None:
        return known
    n = 1
    if isinstance(node, yaml.SequenceNode):
        for child in node.value:
            n += _expanded_size(child, depth + 1, memo)
    elif isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            n += _expanded_size(k, depth + 1, memo) + _expanded_size(v, depth + 1, memo)
    if n > MAX_YAML_NODES:
        raise DocumentError(f"expands to more than {MAX_YAML_NODES} YAML nodes (aliases)")
    memo[id(node)] = n
    return n


def load_yaml(text: str) -> Any:
    """One YAML document as plain data, through the restricted loader, size-checked.

    Raises one of :data:`LOAD_ERRORS` (:func:`yaml_problem` says what it was).
    """
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node, 0, {})
        return loader.construct_document(node)
    finally:
        loader.dispose()


def yaml_problem(exc: BaseException) -> tuple[str, str]:
    """(where, problem) of an exception raised while loading YAML."""
    if isinstance(exc, DocumentError):
        return "", str(exc)
    if isinstance(exc, RecursionError):
        return "", "nested too deeply"
    if isinstance(exc, yaml.YAMLError):
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or (str(exc).splitlines() or ["?"])[0]
        return where, problem
    # ValueError and the like from a scalar's constructor (an int of more than
    # 4300 digits, a date out of range)
    first = (str(exc).splitlines() or [type(exc).__name__])[0]
    return "", f"bad value ({first[:QUOTE_CHARS]})"


LOAD_ERRORS = (yaml.YAMLError, DocumentError, RecursionError, ValueError, OverflowError,
               TypeError)


def parse_yaml(text: str, source: str | Path, *, error: type[InputError]) -> Any:
    """Parse YAML input; ``error`` (naming the file and the line) for anything refused."""
    try:
        return load_yaml(text)
    except LOAD_ERRORS as exc:
        where, problem = yaml_problem(exc)
        label = "" if isinstance(exc, DocumentError) else "malformed YAML"
        msg = f"{label}{where}: {problem}" if label else problem
        raise error(f"{source_name(source)}: {msg}") from None


def validation_message(err: dict, path: str) -> str:
    """One pydantic error as ``path: what`` (the part common to every input file).

    ``err`` is one entry of ``ValidationError.errors()``; ``path`` its dotted field
    path as the caller names it. Unknown and missing fields, then the validator's
    message with the offending value quoted (cut to QUOTE_CHARS).
    """
    typ = err["type"]
    if typ == "extra_forbidden":
        return f"{path}: unknown field"
    if typ == "missing":
        return f"{path}: required field missing"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if not path:  # model-level check: the message names its fields
        return msg
    if "input" in err and typ != "value_error":
        return f"{path}: {msg} (got {quote(err['input'])})"
    return f"{path}: {msg}"


def validate_mapping(model, data: Any, source: str | Path, *, error: type[InputError],
                     what: str, format_error) -> Any:
    """``model.model_validate(data)`` with one-line errors naming ``source``.

    ``data`` must be a mapping of ``what`` fields; the first pydantic error is
    formatted by ``format_error(err) -> "field: message"`` and the count of the others
    appended. Raises ``error``.
    """
    from pydantic import ValidationError

    src = source_name(source)
    if not isinstance(data, dict):
        kind = "empty" if data is None else type(data).__name__
        raise error(f"{src}: expected a mapping of {what} fields, found {kind}")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        more = len(errors) - 1
        tail = f" (and {more} more error{'s' if more > 1 else ''})" if more else ""
        raise error(f"{src}: {format_error(errors[0])}{tail}") from None

