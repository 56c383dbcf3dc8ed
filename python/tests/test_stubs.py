"""The installed stubs (_tether.pyi) match the runtime: every function and
method the stub declares has the parameters inspect.signature reports, with
the same names, kinds and defaults. `**options: Unpack[_BodyOptions]` in the
stub stands for the TypedDict's keys as keyword-only parameters."""

from __future__ import annotations

import ast
import inspect
import math
import pathlib
from typing import Any, Callable, Optional

import pytest

import tether
from tether import _tether

STUB = pathlib.Path(_tether.__file__).with_name("_tether.pyi")
TREE = ast.parse(STUB.read_text())
NO_DEFAULT = object()
UNKNOWN_DEFAULT = object()  # a TypedDict key: optional, its default not written in the stub

# (name, kind, default)
Param = tuple[str, inspect._ParameterKind, object]


def typed_dicts() -> dict[str, list[str]]:
    out = {}
    for node in TREE.body:
        if isinstance(node, ast.ClassDef) and any(getattr(b, "id", None) == "TypedDict" for b in node.bases):
            out[node.name] = [
                item.target.id for item in node.body if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name)
            ]
    return out


def default_value(node: ast.expr) -> object:
    """A stub default: a literal, or math.inf (the queries' max_distance)."""
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and (node.value.id, node.attr) == ("math", "inf"):
        return math.inf
    return ast.literal_eval(node)


def stub_params(fn: ast.FunctionDef) -> list[Param]:
    a = fn.args
    out: list[Param] = []
    positional = [*a.posonlyargs, *a.args]
    defaults: list[Optional[ast.expr]] = [None] * (len(positional) - len(a.defaults)) + list(a.defaults)
    for i, (arg, default) in enumerate(zip(positional, defaults)):
        kind = inspect.Parameter.POSITIONAL_ONLY if i < len(a.posonlyargs) else inspect.Parameter.POSITIONAL_OR_KEYWORD
        out.append((arg.arg, kind, NO_DEFAULT if default is None else default_value(default)))
    if a.vararg:
        out.append((a.vararg.arg, inspect.Parameter.VAR_POSITIONAL, NO_DEFAULT))
    for arg, kw_default in zip(a.kwonlyargs, a.kw_defaults):
        out.append((arg.arg, inspect.Parameter.KEYWORD_ONLY, NO_DEFAULT if kw_default is None else default_value(kw_default)))
    if a.kwarg:
        ann = a.kwarg.annotation
        unpacked = ann.slice.id if isinstance(ann, ast.Subscript) and getattr(ann.value, "id", None) == "Unpack" else None  # type: ignore[attr-defined]
        if unpacked:
            out.extend((key, inspect.Parameter.KEYWORD_ONLY, UNKNOWN_DEFAULT) for key in typed_dicts()[unpacked])
        else:
            out.append((a.kwarg.arg, inspect.Parameter.VAR_KEYWORD, NO_DEFAULT))
    return out


def runtime_params(obj: Callable[..., Any]) -> list[Param]:
    sig = inspect.signature(obj)
    return [
        (p.name, p.kind, NO_DEFAULT if p.default is inspect.Parameter.empty else p.default)
        for p in sig.parameters.values()
    ]


def is_property(fn: ast.FunctionDef) -> bool:
    return any(
        (isinstance(d, ast.Name) and d.id == "property") or (isinstance(d, ast.Attribute) and d.attr == "setter")
        for d in fn.decorator_list
    )


def declared() -> list[tuple[str, ast.FunctionDef, Callable[..., Any], bool]]:
    """(qualified name, stub def, runtime object, is a method) for each function the stub declares."""
    out = []
    for node in TREE.body:
        if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
            out.append((node.name, node, getattr(_tether, node.name), False))
        if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            cls = getattr(_tether, node.name)
            for item in node.body:
                if not isinstance(item, ast.FunctionDef) or is_property(item):
                    continue
                if item.name.startswith("__") and item.name not in ("__init__", "__getstate__", "__setstate__", "__reduce__"):
                    continue  # slot wrappers (__eq__, __hash__) have CPython's own signatures
                if item.name == "__init__":
                    out.append((f"{node.name}.__init__", item, cls, True))
                else:
                    static = any(isinstance(d, ast.Name) and d.id == "staticmethod" for d in item.decorator_list)
                    out.append((f"{node.name}.{item.name}", item, getattr(cls, item.name), not static))
    return out


DECLARED = declared()


def test_the_stub_declares_the_new_api() -> None:
    names = {name for name, *_ in DECLARED}
    for name in ("step_many", "World.set_positions", "World.get_state", "World.set_state", "World.add_sphere"):
        assert name in names
    for name in ("World.cast_ray", "World.cast_rays", "World.cast_sphere", "World.bodies_at", "World.bodies_in_box",
                 "World.events", "World.apply_forces", "Body.apply_force", "Body.apply_impulse", "Body.set_next_pose"):
        assert name in names, name


@pytest.mark.parametrize(("name", "stub", "runtime", "method"), DECLARED, ids=[d[0] for d in DECLARED])
def test_stub_signature_matches_the_runtime(name: str, stub: ast.FunctionDef, runtime: Any, method: bool) -> None:
    expected = stub_params(stub)
    got = runtime_params(runtime)
    if method and not name.endswith("__init__"):
        # pyo3 writes `self` positional-only; the stub writes it plainly.
        assert got[0][0] == "self" and expected[0][0] == "self", name
        got, expected = got[1:], expected[1:]
    elif name.endswith("__init__"):
        assert expected[0][0] == "self"
        expected = expected[1:]  # inspect.signature(cls) leaves self out
    assert [(n, k) for n, k, _ in got] == [(n, k) for n, k, _ in expected], name
    for (pname, _, default), (_, _, want) in zip(got, expected):
        if want is UNKNOWN_DEFAULT:
            assert default is not NO_DEFAULT, f"{name}({pname}) has no default but the stub makes it optional"
        else:
            assert default == want and type(default) is type(want), f"{name}({pname}): runtime {default!r}, stub {want!r}"


def test_every_public_module_function_is_in_the_stub() -> None:
    public = {n for n, v in vars(_tether).items() if callable(v) and not isinstance(v, type) and not n.startswith("_")}
    assert public == {name for name, _, _, method in DECLARED if "." not in name}
    assert set(tether.__all__) >= public
    for name in public:
        doc = getattr(_tether, name).__doc__ or ""
        assert len(doc) > 200 and "Raises ValueError" in doc, f"{name} is not documented"
