"""JSON text read for messages in the file's terms: every object knows its place, so an error can name
the line of a key; a key given twice is an error (``json.loads`` keeps the last silently); the bytes are
UTF-8, a byte order mark before them is read past.

Used by every JSON file a user writes: the task, the process file and a robot folder's resource.json.
"""

from __future__ import annotations

import json
import json.decoder
import json.scanner
import re
from pathlib import Path

from stiffmill.core.errors import InputError

__all__ = ["DuplicateKeyError", "repeated_key", "parse_task_json", "line_of", "parse_task_text", "task_text", "json_file_text"]


_COLON = re.compile(r"[ \t\n\r]*:")  # after a string: it is a key (JSON's whitespace, however much)


class _Obj(dict):
    """A JSON object that remembers where it was in the text (for line numbers in messages)."""

    __slots__ = ("text", "start", "end")


class DuplicateKeyError(ValueError):
    """A key given twice in one JSON object (``key``; ``lineno``: the line of its second appearance)."""

    def __init__(self, key: str, lineno: int):
        super().__init__(f"duplicate key {key!r}")
        self.key, self.lineno = key, lineno


def _members(s: str, i: int, end: int, key: str):
    """Positions in ``s`` of the member ``key`` of the object ``s[i:end]`` (at its own depth, skipping
    strings and nested values)."""
    depth, j = 0, i
    while j < end:
        c = s[j]
        if c == '"':
            k = j + 1
            while k < end and s[k] != '"':
                k += 2 if s[k] == "\\" else 1
            if depth == 1 and _COLON.match(s, k + 1) and json.loads(s[j:k + 1]) == key:
                yield j
            j = k + 1
            continue
        if c in "{[":
            depth += 1
        elif c in "}]":
            depth -= 1
        j += 1


def repeated_key(pairs: list):
    """The first key of an object's ``(key, value)`` pairs that is given a second time, else None."""
    seen: set = set()
    return next((k for k, _ in pairs if k in seen or seen.add(k)), None)


def parse_task_json(text: str):
    """``json.loads`` whose objects also know their place in ``text`` (for line numbers in messages); a key
    given twice in an object raises :class:`DuplicateKeyError`."""
    dec = json.JSONDecoder()

    def parse_object(s_and_end, strict, scan_once, object_hook, object_pairs_hook, memo=None,
                     _w=json.decoder.WHITESPACE.match):
        s, start = s_and_end
        pairs, end = json.decoder.JSONObject(s_and_end, strict, scan_once, object_hook, list, memo, _w)
        obj = dict(pairs)
        if len(obj) != len(pairs):  # json.loads keeps the last silently: which one was meant?
            key = repeated_key(pairs)
            at = list(_members(s, start - 1, end, key))
            raise DuplicateKeyError(key, s.count("\n", 0, at[1] if len(at) > 1 else start) + 1)
        out = _Obj(obj)
        out.text, out.start, out.end = s, start - 1, end
        return out, end

    dec.parse_object = parse_object
    dec.scan_once = json.scanner.py_make_scanner(dec)
    return dec.decode(text)


def line_of(obj, key: str | None = None) -> int | None:
    """Line of ``obj`` (an object read by :func:`parse_task_json`), or of its member ``key``."""
    if not isinstance(obj, _Obj):
        return None
    pos = obj.start if key is None else next(_members(obj.text, obj.start, obj.end, key), obj.start)
    return obj.text.count("\n", 0, pos) + 1


def parse_task_text(text: str, source: str = "<task>"):
    """The JSON document of a file's text (objects that know their lines); a syntax error or a key given
    twice is an :class:`InputError` naming ``source`` and the line."""
    try:
        return parse_task_json(text)
    except DuplicateKeyError as exc:
        raise InputError(f"{source}:{exc.lineno}", exc.key, "is given a second time in its object: give it "
                                                             "once") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{source}:{exc.lineno}", InputError.NO_VALUE,
                         f"is not valid JSON at column {exc.colno}: {exc.msg}") from None
    except (RecursionError, ValueError):  # nested too deeply, a number of too many digits
        raise InputError(source, InputError.NO_VALUE, "is not valid JSON: nested too deeply or a number too long") from None


def task_text(data: bytes, source: str) -> str:
    """A JSON file's bytes as text (UTF-8, as JSON files are; a byte order mark before it is read past, as
    RFC 8259 allows and Windows editors write)."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(source, InputError.NO_VALUE, f"is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at "
                                                      f"offset {exc.start}); JSON files are UTF-8") from None


def json_file_text(path: str | Path) -> str:
    """The text of a JSON file (UTF-8); a file that cannot be read or decoded is an InputError naming it."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(str(p), InputError.NO_VALUE, f"cannot be read: {exc.strerror}") from None
    return task_text(data, str(p))
