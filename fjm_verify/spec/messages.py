"""Problem messages of the spec stage: where a problem is and how it reads.

A problem is addressed by its location in the document (``Loc``, a path of keys and list
indices) and the YAML line of that location (``LineMap``, from :mod:`.yaml_reader`); it reads
``file:line: field.path: message``. This module holds that vocabulary (``_Issues``, the
problems a validator of :mod:`.document` raises, each at a path below its value; ``_short``
and ``_num``, which quote a value; ``_fmt_loc`` and ``_line_of``) and turns pydantic's
validation errors into such messages (``_format_errors``): union branches merged into one
message, pydantic's wording replaced by the spec author's, a close match suggested for an
unknown key. It knows nothing of the document's models; the loader passes their field names.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

from pydantic import ValidationError

Loc = tuple[str | int, ...]

#: Line (1-based) of every location of the document that the YAML gave.
LineMap = dict[Loc, int]


class _Issues(ValueError):
    """Problems of one value, each addressed by a path below the value (``()``: the value)."""

    def __init__(self, items: Sequence[tuple[Loc, str]]) -> None:
        self.items = [(tuple(sub), msg) for sub, msg in items]
        super().__init__("; ".join(msg for _, msg in self.items))


def _raise(items: Sequence[tuple[Loc, str]]) -> None:
    if items:
        raise _Issues(items)


def _short(value: Any, limit: int = 60) -> str:
    try:
        text = repr(value)
    except ValueError:  # an integer past Python's 4300-digit limit on int-to-str conversion
        text = f"<an integer of about {int(abs(value).bit_length() * math.log10(2)) + 1} digits>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _fmt_loc(loc: Sequence[Any]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part == "<key>":
            continue
        else:
            text = str(part)   # a key of the spec: escaped when it would act on a terminal
            out += ("." if out else "") + (text if text.isprintable() else repr(text))
    out = out or "(top level)"
    return out if len(out) <= 100 else out[:97] + "..."


def _line_of(loc: Loc, lines: LineMap) -> int | None:
    while loc:
        if loc in lines:
            return lines[loc]
        loc = loc[:-1]
    return lines.get(())


# --------------------------------------------------------------------------------------------
# Turning pydantic's errors into messages
# --------------------------------------------------------------------------------------------

# Branch names pydantic puts into the location of a union member; noise to a spec author.
_UNION_TAGS = {"float", "str", "int", "bool", "list[float]", "list[list[float]]"}


def _is_tag(part: Any) -> bool:
    if not isinstance(part, str):
        return False
    return (part in _UNION_TAGS or part.startswith("function-")
            or (part.startswith("<") and part.endswith(">")))


_BOUNDS = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="),
           "less_than": ("lt", "<"), "less_than_equal": ("le", "<=")}

_KIND_NAMES = {"float_type": "a number", "float_parsing": "a number", "int_type": "an integer",
               "int_from_float": "an integer", "finite_number": "a finite number",
               "list_type": "a list", "string_type": "a string", "bool_type": "true or false",
               "model_type": "a mapping of fields", "dict_type": "a mapping",
               "model_attributes_type": "a mapping of fields"}


def _describe(err: Mapping[str, Any], fields: Sequence[str]) -> str:
    """One pydantic error in the spec author's words (``fields``: every field name of the
    document, for the 'did you mean' of an unknown key)."""
    kind = err["type"]
    got = err.get("input")
    ctx = err.get("ctx") or {}
    if kind == "missing":
        return "required field is missing"
    if kind == "extra_forbidden":
        key = err["loc"][-1] if err["loc"] else "?"
        close = difflib.get_close_matches(str(key), fields, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return f"unknown key {key!r}{hint}"
    if kind in ("float_type", "int_type") and isinstance(got, int) and not isinstance(got, bool):
        if abs(got) > 1.7e308:
            return f"number too large: {_short(got, 30)}"
    if kind in _KIND_NAMES:
        return f"expected {_KIND_NAMES[kind]}, got {_short(got)}"
    if kind in _BOUNDS:
        key, rel = _BOUNDS[kind]
        return f"expected a number {rel} {_num(ctx.get(key))}, got {_num(got)}"
    if kind == "literal_error":
        return f"expected {ctx.get('expected', '')}, got {_short(got)}"
    if kind == "too_short":
        return (f"expected at least {ctx.get('min_length')} item(s), got "
                f"{ctx.get('actual_length')}")
    if kind == "too_long":
        return (f"expected at most {ctx.get('max_length')} item(s), got "
                f"{ctx.get('actual_length')}")
    if kind in ("rho_form", "matrix_form"):
        return f"{err.get('msg')}, got {_short(got)}"
    msg = str(err.get("msg", kind))
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if msg.startswith("Input should be"):
        msg = "expected" + msg[len("Input should be"):] + f", got {_short(got)}"
    return msg


def _num(value: Any) -> str:
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**300:
        digits = int(abs(value).bit_length() * math.log10(2)) + 1
        return f"an integer of about {digits} digits"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return f"{value:g}"
    return _short(value)


_EXPECTED = re.compile(r"expected (.+), got (.+)", re.DOTALL)


def _merge(texts: list[str]) -> str:
    """One message for a value that failed every branch of a union."""
    if len(texts) == 1:
        return texts[0]
    matches = [_EXPECTED.fullmatch(t) for t in texts]
    if all(matches) and len({m.group(2) for m in matches if m}) == 1:
        wanted = [m.group(1) for m in matches if m]
        return f"expected {' or '.join(wanted)}, got {matches[0].group(2)}"  # type: ignore[union-attr]
    return " | ".join(texts)


def _format_errors(exc: ValidationError, lines: LineMap, path: str, fields: Sequence[str]
                   ) -> list[tuple[int, str]]:
    # Errors pydantic reports at one location come from the branches of a union (a value
    # that fits none of them) and are merged into one message; the problems a validator of
    # the document reports (_Issues) are distinct and stay one message each.
    grouped: dict[tuple[Loc, int], list[str]] = {}
    for k, err in enumerate(exc.errors(include_url=False)):
        base = tuple(p for p in err["loc"] if not _is_tag(p))
        error = (err.get("ctx") or {}).get("error")
        if isinstance(error, _Issues):
            for j, (sub, msg) in enumerate(error.items):
                grouped[(base + sub, -1 - k * 1000 - j)] = [msg]
        else:
            texts = grouped.setdefault((base, 0), [])
            text = _describe(err, fields)
            if text not in texts:
                texts.append(text)
    out = []
    seen: set[str] = set()
    for (loc, _), texts in grouped.items():
        line = _line_of(loc, lines)
        where = f"{path}:{line}" if line else path
        message = f"{where}: {_fmt_loc(loc)}: {_merge(texts)}"
        if message not in seen:
            seen.add(message)
            out.append((line or 0, message))
    return out

