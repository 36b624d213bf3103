"""The line-aware YAML reader of the spec stage.

The YAML is composed with PyYAML's safe loader (``_SpecLoader``: no Python tags, no object
construction; YAML 1.2 floats such as ``1e-3`` are read as numbers) and turned into plain data
by ``_Reader``, which remembers the line of every node (a ``LineMap``) and refuses what the
format does not allow: tags other than the core ones, merge keys, non-string and duplicate
keys, the YAML 1.1 numbers YAML 1.2 reads otherwise (base 60, ``1_000``, octal ``010``,
binary), recursive aliases. The size and depth limits of
:mod:`fjm_verify.limits` are enforced before and while composing, so an alias bomb or a
pathological nesting is refused quickly. ``_compose`` is the entry point: text in, data and
line map out, or a :class:`~fjm_verify.errors.SpecError` with every problem found.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import yaml

from .. import limits
from ..errors import SpecError
from .messages import LineMap, Loc, _fmt_loc, _short

#: Bounds on the YAML document (fjm_verify.limits): far above any real spec, low enough that
#: an alias bomb or a pathological nesting is refused quickly instead of exhausting memory or
#: the stack.
_MAX_YAML_NODES = limits.MAX_YAML_NODES
_MAX_YAML_DEPTH = limits.MAX_YAML_DEPTH


class _SpecLoader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats without a dot or exponent sign (``1e-3``,
    ``2E5``), which YAML 1.1 would leave as strings, and that counts the nodes it composes,
    refusing a document of more than :data:`_MAX_YAML_NODES` before it is built whole."""

    composed = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self.composed += 1
        if self.composed > _MAX_YAML_NODES:
            raise _TooLarge(f"more than {_MAX_YAML_NODES} YAML nodes (a spec of the most "
                            f"links allowed, {limits.MAX_LINKS}, needs a few thousand)")
        return super().compose_node(parent, index)


_SpecLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)

# and a signed number with a leading dot (-.5, +.5), which PyYAML's own float pattern misses
_SpecLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]\.[0-9]+$"), list("-+"))

_CORE = "tag:yaml.org,2002:"
_CONSTRUCT = yaml.constructor.SafeConstructor()
_SCALAR_TAGS: dict[str, Callable[[yaml.ScalarNode], Any]] = {
    _CORE + "str": _CONSTRUCT.construct_yaml_str,
    _CORE + "int": _CONSTRUCT.construct_yaml_int,
    _CORE + "float": _CONSTRUCT.construct_yaml_float,
    _CORE + "bool": _CONSTRUCT.construct_yaml_bool,
    _CORE + "null": _CONSTRUCT.construct_yaml_null,
    _CORE + "timestamp": lambda node: str(node.value),  # a date is no number: keep the text
}


def _tag_text(tag: str) -> str:
    return "!!" + tag[len(_CORE):] if tag.startswith(_CORE) else tag


def _yaml11_only(text: str, integer: bool) -> str | None:
    """Why a number PyYAML read is refused: the YAML 1.1 forms whose value YAML 1.2 reads
    differently or not at all (``1:30`` base 60, ``1_000``, ``010`` octal 8, ``0b101``)."""
    if ":" in text:
        return "a YAML 1.1 base-60 number"
    if "_" in text:
        return "a YAML 1.1 number with '_' separators (a string in YAML 1.2)"
    if integer and re.fullmatch(r"[-+]?0[0-7]+", text) and int(text, 8) != int(text, 10):
        return (f"a YAML 1.1 octal number ({int(text, 8)} there; YAML 1.2 reads it as "
                f"{int(text, 10)})")
    if integer and re.fullmatch(r"[-+]?0b[01]+", text):
        return "a YAML 1.1 binary number"
    return None


class _Reader:
    """Turns a composed YAML node tree into plain data, recording each node's line."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.lines: LineMap = {}
        self.problems: list[tuple[int, str]] = []
        self.nodes = 0
        self.active: set[int] = set()

    def fail(self, line: int, loc: Loc, message: str) -> None:
        self.problems.append((line, f"{self.path}:{line}: {_fmt_loc(loc)}: {message}"))

    def read(self, node: yaml.Node, loc: Loc, line: int) -> Any:
        self.lines.setdefault(loc, line)
        self.nodes += 1
        if self.nodes > _MAX_YAML_NODES:
            raise _TooLarge(f"more than {_MAX_YAML_NODES} YAML values once aliases are "
                            "expanded (every use of an alias counts)")
        if len(loc) > _MAX_YAML_DEPTH:
            self.fail(line, loc, f"nested deeper than {_MAX_YAML_DEPTH} levels")
            return None
        if id(node) in self.active:
            self.fail(line, loc, "recursive YAML alias")
            return None
        if isinstance(node, yaml.ScalarNode):
            construct = _SCALAR_TAGS.get(node.tag)
            if node.tag in (_CORE + "int", _CORE + "float"):
                why = _yaml11_only(str(node.value), node.tag == _CORE + "int")
                if why is not None:
                    self.fail(line, loc, f"{_short(node.value, 40)} is {why}; write the value "
                              "in decimal (or quote it if it is text)")
                    return None
            if construct is None:
                self.fail(line, loc, f"YAML tag {_tag_text(node.tag)!r} is not allowed")
                return None
            try:
                return construct(node)
            except Exception as exc:  # noqa: BLE001 - PyYAML raises KeyError, IndexError, ...
                detail = str(exc) if isinstance(exc, (yaml.YAMLError, ValueError)) else \
                    "not a valid value of that type"
                if "integer string conversion" in detail:   # Python's guard on huge ints
                    digits = sum(ch.isdigit() for ch in str(node.value))
                    detail = (f"an integer of {digits} digits, far beyond any value a spec "
                              "can take (docs/limits.md)")
                self.fail(line, loc, f"cannot read {_short(node.value, 40)} as "
                          f"{_tag_text(node.tag)}: {detail}")
                return None
        self.active.add(id(node))
        try:
            if isinstance(node, yaml.SequenceNode):
                if node.tag != _CORE + "seq":
                    self.fail(line, loc, f"YAML tag {_tag_text(node.tag)!r} is not allowed")
                    return None
                return [self.read(v, loc + (i,), v.start_mark.line + 1)
                        for i, v in enumerate(node.value)]
            if node.tag != _CORE + "map":
                self.fail(line, loc, f"YAML tag {_tag_text(node.tag)!r} is not allowed")
                return None
            out: dict[str, Any] = {}
            for key_node, value_node in node.value:
                key_line = key_node.start_mark.line + 1
                if key_node.tag == _CORE + "merge":
                    self.fail(key_line, loc, "YAML merge keys ('<<') are not supported; write "
                              "the fields out")
                    continue
                key = self.read(key_node, loc + ("<key>",), key_line)
                if not isinstance(key, str):
                    self.fail(key_line, loc, f"keys must be strings, got {key!r}")
                    continue
                if key in out:
                    self.fail(key_line, loc + (key,), "duplicate key")
                    continue
                out[key] = self.read(value_node, loc + (key,), key_line)
            return out
        finally:
            self.active.discard(id(node))


class _TooLarge(Exception):
    pass


_OPEN_TOKENS = (yaml.FlowSequenceStartToken, yaml.FlowMappingStartToken,
                yaml.BlockSequenceStartToken, yaml.BlockMappingStartToken)
_CLOSE_TOKENS = (yaml.FlowSequenceEndToken, yaml.FlowMappingEndToken, yaml.BlockEndToken)


def _check_depth(text: str, path: str) -> None:
    """Refuse pathological nesting before the (recursive) composer sees it."""
    depth = 0
    for token in yaml.scan(text, Loader=_SpecLoader):  # the scanner is iterative
        if isinstance(token, _OPEN_TOKENS):
            depth += 1
            if depth > _MAX_YAML_DEPTH:
                line = token.start_mark.line + 1
                raise SpecError(path, [f"{path}:{line}: YAML nested deeper than "
                                       f"{_MAX_YAML_DEPTH} levels"])
        elif isinstance(token, _CLOSE_TOKENS):
            depth -= 1


def _compose(text: str, path: str) -> tuple[Any, LineMap]:
    try:
        _check_depth(text, path)
        loader = _SpecLoader(text)
        try:
            node = loader.get_single_node()
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else path
        problem = getattr(exc, "problem", None) or str(exc)
        context = getattr(exc, "context", None)
        detail = f"{problem} ({context})" if context else problem
        raise SpecError(path, [f"{where}: YAML syntax error: {detail}"]) from None
    except RecursionError:
        raise SpecError(path, [f"{path}: YAML nested too deeply to read"]) from None
    except _TooLarge as exc:
        raise SpecError(path, [f"{path}: the spec is too large: {exc} (docs/limits.md)"]) \
            from None
    if node is None:
        raise SpecError(path, [f"{path}: the file is empty"])
    reader = _Reader(path)
    try:
        data = reader.read(node, (), node.start_mark.line + 1)
    except _TooLarge as exc:
        raise SpecError(path, [f"{path}: the spec is too large: {exc} (docs/limits.md)"]) \
            from None
    if reader.problems:
        raise SpecError(path, [text for _, text in sorted(reader.problems, key=lambda p: p[0])])
    return data, reader.lines

