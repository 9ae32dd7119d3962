"""Defaults are written once: every default in the stubs equals the one the native module's
signatures show, and every config class's keyword defaults equal the Rust `Default` (what
`from_dict({})` builds through serde)."""

from __future__ import annotations

import ast
import inspect
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import boombox_rs
from boombox_rs import _native

STUB = Path(_native.__file__).with_name("_native.pyi")
if not STUB.exists():  # an installed (non-editable) wheel next to its stubs, or the source tree
    STUB = Path(boombox_rs.__file__).with_name("_native.pyi")
CONFIG_CLASSES = ["FeatureConfig", "DetectorConfig", "BoxGeometry", "MicLayout", "CameraModel"]
# A stub default `...` stands for a value a signature cannot show; its comment says which.
ELLIPSIS_COMMENT = re.compile(r"^\s*(\w+):[^=]*= \.\.\.,\s*# (.+)$")


def stub_functions() -> dict[str, ast.FunctionDef]:
    """Every function and method of the stub, as "name" or "Class.name"."""
    tree = ast.parse(STUB.read_text())
    found: dict[str, ast.FunctionDef] = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            found[node.name] = node
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    found[f"{node.name}.{item.name}"] = item
    return found


def stub_defaults(fn: ast.FunctionDef) -> dict[str, Any]:
    args = fn.args
    positional = args.posonlyargs + args.args
    out: dict[str, Any] = {}
    for arg, default in zip(positional[len(positional) - len(args.defaults) :], args.defaults, strict=True):
        out[arg.arg] = ast.literal_eval(default)
    for arg, kw_default in zip(args.kwonlyargs, args.kw_defaults, strict=True):
        if kw_default is not None:
            out[arg.arg] = ast.literal_eval(kw_default)
    return out


def runtime_signature(qualname: str) -> inspect.Signature | None:
    owner, _, name = qualname.rpartition(".")
    if owner:
        cls = getattr(_native, owner)
        target = cls if name in ("__new__", "__init__") else getattr(cls, name)
    else:
        target = getattr(_native, name)
    try:
        return inspect.signature(target)
    except ValueError:  # no text signature (a dunder pyo3 adds, such as __eq__)
        return None


WITH_DEFAULTS = {q: fn for q, fn in stub_functions().items() if stub_defaults(fn)}


def test_the_stub_has_functions_with_defaults() -> None:
    assert {"render", "tdoa_locate", "FeatureConfig.__new__", "CameraModel.__new__"} <= WITH_DEFAULTS.keys()


@pytest.mark.parametrize("qualname", sorted(WITH_DEFAULTS))
def test_stub_defaults_equal_the_runtime_signature(qualname: str) -> None:
    sig = runtime_signature(qualname)
    assert sig is not None, f"{qualname} has defaults in the stub but no runtime signature"
    runtime = {p.name: p.default for p in sig.parameters.values() if p.default is not inspect.Parameter.empty}
    stub = stub_defaults(WITH_DEFAULTS[qualname])
    assert stub == runtime, f"{qualname}: stub defaults {stub} differ from the runtime's {runtime}"


def runtime_callables() -> dict[str, Any]:
    """Every public function, constructor and public method of the native module, by stub name."""
    out: dict[str, Any] = {}
    for name in boombox_rs.__all__:
        obj = getattr(_native, name)
        if isinstance(obj, type):
            if issubclass(obj, BaseException):
                continue
            out[f"{name}.__new__"] = obj
            out |= {f"{name}.{m}": getattr(obj, m) for m in vars(obj) if not m.startswith("_")}
        elif callable(obj):
            out[name] = obj
    return out


def test_every_runtime_default_is_in_the_stub() -> None:
    for qualname, target in runtime_callables().items():
        try:
            sig = inspect.signature(target)
        except (ValueError, TypeError):  # a getter, or no text signature
            continue
        if any(p.default is not inspect.Parameter.empty for p in sig.parameters.values()):
            assert qualname in WITH_DEFAULTS, f"{qualname}{sig} has defaults the stub does not show"


def same(a: Any, b: Any) -> bool:
    """Equal, where a float32 field (written by Rust with float32 precision) counts as equal to the
    float64 literal it rounds from."""
    return a == b or (isinstance(a, float) and isinstance(b, float) and np.float32(a) == np.float32(b))


@pytest.mark.parametrize("name", CONFIG_CLASSES)
def test_config_keyword_defaults_are_the_rust_defaults(name: str) -> None:
    cls = getattr(boombox_rs, name)
    rust = cls.from_dict({})  # serde fills every field from the Rust Default
    assert cls() == rust, f"{name}() differs from the Rust default {rust!r}"
    rust_fields = rust.to_dict()
    sig = inspect.signature(cls)
    for p in sig.parameters.values():
        if p.default in (None, ...):
            continue  # None: the Rust default itself; ...: checked against the stub's comment below
        assert p.default == rust_fields[p.name], (
            f"{name}({p.name}={p.default!r}): the Rust default is {rust_fields[p.name]!r}"
        )
        assert getattr(rust, p.name) == rust_fields[p.name]


def test_defaults_a_signature_cannot_show_are_the_rust_defaults() -> None:
    """`name: T = ...,  # value` in a stub constructor: the value is the Rust default."""
    seen = 0
    current = None
    for line in STUB.read_text().splitlines():
        if m := re.match(r"^class (\w+)", line):
            current = m.group(1)
        if m := ELLIPSIS_COMMENT.match(line):
            assert current in CONFIG_CLASSES, f"{line.strip()!r}: a `...` default outside a config class"
            field, value = m.group(1), eval(m.group(2), {"__builtins__": {}})  # noqa: S307 - our own stub
            rust = getattr(boombox_rs, current).from_dict({}).to_dict()[field]
            assert same(value, rust), f"{current}.{field}: the stub says {value!r}, the Rust default is {rust!r}"
            seen += 1
    assert seen >= 4


def test_box_defaults_agree_with_each_other() -> None:
    from boombox_rs import BoxConfig, BoxGeometry, CameraModel, MicLayout

    assert CameraModel.cropped_to_floor() == CameraModel()
    assert BoxConfig().camera == CameraModel() and BoxConfig().geometry == BoxGeometry()
    assert BoxConfig().mics == MicLayout()
    assert BoxConfig().sample_rate == boombox_rs.FeatureConfig().sample_rate
