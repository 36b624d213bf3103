"""Every public function with more than one argument documents them (numpydoc).

A public function or method (name not starting with '_', in a public class when a method;
properties, setters and pydantic validators/serializers excluded) that takes more than one
argument besides self/cls must have a ``Parameters`` section, and a ``Returns`` section when
its return annotation is not None.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "fjm_verify"

_SKIP_DECORATORS = ("property", "model_validator", "field_validator", "model_serializer")


def _skipped_decorator(d: ast.expr) -> bool:
    if isinstance(d, ast.Call):
        d = d.func
    if isinstance(d, ast.Name):
        return d.id in _SKIP_DECORATORS
    if isinstance(d, ast.Attribute):
        return d.attr == "setter"
    return False


def _returns_none(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    r = fn.returns
    return r is None or (isinstance(r, ast.Constant) and r.value is None) or (
        isinstance(r, ast.Constant) and r.value == "None")


def _offenders(path: Path, rel: str) -> list[str]:
    out: list[str] = []

    def visit(node: ast.AST, cls: str | None) -> None:
        for n in ast.iter_child_nodes(node):
            if isinstance(n, ast.ClassDef):
                if not n.name.startswith("_"):
                    visit(n, n.name)
            elif isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if n.name.startswith("_") or any(_skipped_decorator(d)
                                                  for d in n.decorator_list):
                    continue
                a = n.args
                args = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs
                        if x.arg not in ("self", "cls")]
                if len(args) <= 1:
                    continue
                doc = ast.get_docstring(n) or ""
                lacks = []
                if "Parameters\n" not in doc:
                    lacks.append("Parameters")
                if not _returns_none(n) and "Returns\n" not in doc:
                    lacks.append("Returns")
                if lacks:
                    name = f"{cls}.{n.name}" if cls else n.name
                    out.append(f"{rel}:{n.lineno} {name}: no {' or '.join(lacks)}")

    visit(ast.parse(path.read_text(encoding="utf-8")), None)
    return out


def test_public_functions_document_parameters_and_returns() -> None:
    missing: list[str] = []
    files = sorted(PACKAGE.rglob("*.py"))
    assert files, f"no sources under {PACKAGE}"
    for path in files:
        rel = path.relative_to(PACKAGE.parent).as_posix()
        missing.extend(_offenders(path, rel))
    assert not missing, ("public functions with more than one argument lacking numpydoc "
                         "sections:\n" + "\n".join(missing))
