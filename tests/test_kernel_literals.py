"""No compiled kernel passes a literal int or bool to a compiled callee.

numba specializes a jitted function on every literal argument it receives from compiled code
(``Literal[int](0)``, ``Literal[bool](True)``): ``f(0, ...)`` and ``f(1, ...)`` compile two
copies of ``f`` and of everything below it, seconds of CPU each on a cold cache
(docs/benchmarks.md, "Compile time"). Run-time values (``np.int64(k)``, a comparison, a value
read from an array) compile one copy. A module-level int constant is a literal too, and so is
a parameter of an ``inline="always"`` helper that one of its call sites passes a literal: the
helper's body is pasted into the caller with the constant in place.

Callees inlined with ``inline="always"`` are exempt: they have no copies of their own. The
check reads the source (no compilation), so it is cheap.
"""

from __future__ import annotations

import ast
import importlib
import inspect
from pathlib import Path

import pytest
from numba.core.registry import CPUDispatcher

KERNEL_MODULES = (
    "aerobat_gym.physics.aero",
    "aerobat_gym.physics.dynamics",
    "aerobat_gym.physics.initial",
    "aerobat_gym.physics.integrate",
    "aerobat_gym.physics.linkage",
    "aerobat_gym.physics.readout",
    "aerobat_gym.physics.so3",
    "aerobat_gym.physics.symmetry",
    "aerobat_gym.envs.kernels",
)


def _dispatcher(mod, func: ast.expr) -> CPUDispatcher | None:
    """The package dispatcher a call's target names in ``mod`` (``f`` or ``module.f``)."""
    target = None
    if isinstance(func, ast.Name):
        target = getattr(mod, func.id, None)
    elif isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name):
        owner = getattr(mod, func.value.id, None)
        target = getattr(owner, func.attr, None) if owner is not None else None
    return target if isinstance(target, CPUDispatcher) else None


def _inlined(d: CPUDispatcher) -> bool:
    return d.targetoptions.get("inline") == "always"


def _calls():
    """(module, enclosing dispatcher, call node, callee dispatcher) for every call from a
    compiled function of the kernel modules to a package dispatcher."""
    out = []
    for name in KERNEL_MODULES:
        mod = importlib.import_module(name)
        tree = ast.parse(Path(inspect.getfile(mod)).read_text(encoding="utf-8"))
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef):
                continue
            outer = getattr(mod, fn.name, None)
            if not isinstance(outer, CPUDispatcher):
                continue
            for call in ast.walk(fn):
                if isinstance(call, ast.Call):
                    callee = _dispatcher(mod, call.func)
                    if callee is not None:
                        out.append((mod, outer, fn, call, callee))
    return out


def _is_literal(mod, arg: ast.expr, literal_params: set[str]) -> bool:
    if isinstance(arg, ast.Constant):
        return type(arg.value) in (int, bool)
    if isinstance(arg, ast.Name):
        return type(getattr(mod, arg.id, None)) in (int, bool) or arg.id in literal_params
    return False


def test_the_scan_sees_the_kernels() -> None:
    calls = _calls()
    callees = {callee.py_func.__name__ for *_, callee in calls}
    # the step's chain is found: a scan that saw nothing would pass vacuously
    assert {"kinematic_inputs", "solve_ks", "ks_solve_step", "read_state", "assemble"} <= callees


def test_no_literal_arguments_to_compiled_callees() -> None:
    calls = _calls()
    # parameters of inlined helpers that a call site binds to a literal
    literal_params: dict[CPUDispatcher, set[str]] = {}
    for _ in range(3):  # inlined helpers call inlined helpers: propagate a few levels
        for mod, outer, _fn, call, callee in calls:
            if not _inlined(callee):
                continue
            params = list(inspect.signature(callee.py_func).parameters)
            bound = literal_params.get(outer, set())
            for i, arg in enumerate(call.args):
                if i < len(params) and _is_literal(mod, arg, bound):
                    literal_params.setdefault(callee, set()).add(params[i])
    bad = []
    for mod, outer, fn, call, callee in calls:
        if _inlined(callee):
            continue
        bound = literal_params.get(outer, set()) if _inlined(outer) else set()
        for i, arg in enumerate(call.args):
            if _is_literal(mod, arg, bound):
                bad.append(
                    f"{mod.__name__}.{fn.name} line {call.lineno}: "
                    f"{callee.py_func.__name__}(arg {i} = {ast.unparse(arg)})"
                )
    if bad:
        pytest.fail(
            "literal int/bool arguments compile one copy of the callee per value; pass "
            "np.int64(...) / np.bool_(...) or a run-time value:\n" + "\n".join(bad)
        )
