"""The layering of docs/contributing.md, checked rather than hoped for.

`physics/`, `params.py` and `control/` must never pull in Gymnasium, Stable-Baselines3,
torch or the env adapter. Each import check runs in a fresh interpreter, since this test
process may already have loaded any of them.

`aerobat_gym/__init__.py` sits on top of every layer (it calls Gymnasium's `register`), so the
fresh process puts a bare package object in `sys.modules["aerobat_gym"]` without running
`__init__.py`: only the layer under test and what it imports get loaded.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "aerobat_gym"
FORBIDDEN_TOP_LEVEL = ("gymnasium", "stable_baselines3", "torch")

# Loads `aerobat_gym` as an empty package (no __init__.py run), imports the given modules,
# and prints any forbidden top-level module that ended up in sys.modules.
PROBE = """
import importlib, importlib.util, sys
spec = importlib.util.find_spec("aerobat_gym")
sys.modules["aerobat_gym"] = importlib.util.module_from_spec(spec)
for name in sys.argv[1:]:
    importlib.import_module(name)
print(" ".join(m for m in {forbidden!r} if m in sys.modules))
"""


def loaded_forbidden(*modules: str, forbidden: tuple[str, ...] = FORBIDDEN_TOP_LEVEL) -> list[str]:
    """Import `modules` in a fresh interpreter; return the `forbidden` modules it loaded."""
    code = PROBE.format(forbidden=forbidden)
    result = subprocess.run(
        [sys.executable, "-c", code, *modules],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, f"importing {modules} failed:\n{result.stderr}"
    return result.stdout.split()


def layer_files(layer: str) -> list[Path]:
    """The .py files of a layer given as a path under aerobat_gym/ (a package or a module)."""
    path = PACKAGE / layer
    if path.is_dir():
        return sorted(path.rglob("*.py"))
    module = path.with_suffix(".py")
    return [module] if module.exists() else []


def imported_modules(path: Path, module: str | None = None) -> set[str]:
    """Absolute names of every module a file imports, relative imports resolved (``module``:
    the file's dotted module name, by default from its place under the repository)."""
    parts = module.split(".") if module else list(path.relative_to(ROOT).with_suffix("").parts)
    package = parts[:-1]  # the package a relative import starts from, for modules and __init__
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            prefix = ".".join([*base, node.module] if node.module else base)
            names.add(prefix)
            # `from aerobat_gym import envs` imports a submodule too.
            names.update(f"{prefix}.{alias.name}" for alias in node.names)
    return names


def test_physics_and_params_load_no_learning_stack() -> None:
    assert loaded_forbidden("aerobat_gym.physics", "aerobat_gym.params") == []


def test_metrics_load_no_learning_stack() -> None:
    # the one metrics module is pure NumPy, shared by the studies, evaluate.py and the callbacks
    assert loaded_forbidden("aerobat_gym.metrics") == []


def test_control_loads_no_learning_stack() -> None:
    assert loaded_forbidden("aerobat_gym.control") == []


def test_envs_load_no_learning_library() -> None:
    assert set(loaded_forbidden("aerobat_gym.envs")) <= {"gymnasium"}


def test_envs_load_no_viewer_library() -> None:
    """viser (the ``viewer`` extra) loads only when a human-mode env starts its server: the
    browser scene (envs/browser.py) imports, but does not load it (a check with teeth only
    where viser is installed)."""
    loaded = loaded_forbidden(
        "aerobat_gym.envs", "aerobat_gym.envs.browser", forbidden=("viser", "aerobat_gym.viewer")
    )
    assert loaded == []


#: What each layer's source must never import (a module or any of its submodules): the arrows
#: that would point up the house (docs/contributing.md). Physics knows neither the controllers
#: nor the envs; the envs know no learning library and no study; the agents never reach into a
#: study (the studies sit on top of the envs, beside the agents).
LEARNING = ("gymnasium", "stable_baselines3", "torch")
FORBIDDEN_IMPORTS = {
    "params.py": (*LEARNING, "aerobat_gym.physics", "aerobat_gym.control", "aerobat_gym.envs",
                  "aerobat_gym.studies", "aerobat_gym.viewer", "agents"),
    "layout.py": (*LEARNING, "aerobat_gym.physics", "aerobat_gym.envs", "aerobat_gym.viewer",
                  "agents"),
    "physics": (*LEARNING, "aerobat_gym.control", "aerobat_gym.envs", "aerobat_gym.studies",
                "aerobat_gym.viewer", "agents"),
    "control": (*LEARNING, "aerobat_gym.envs", "aerobat_gym.studies", "aerobat_gym.viewer",
                "agents"),
    "metrics.py": (*LEARNING, "aerobat_gym.envs", "aerobat_gym.studies", "aerobat_gym.viewer",
                   "agents"),
    # human mode's browser scene is envs/browser.py, which the playback viewer reuses: the
    # arrow points from the viewer down to the envs, never up
    "envs": ("stable_baselines3", "torch", "aerobat_gym.studies", "aerobat_gym.viewer", "agents"),
    # the viewer sits on the envs and may use agents (which load SB3 and torch themselves)
    "viewer": ("stable_baselines3", "torch", "aerobat_gym.studies"),
}  # fmt: skip
AGENTS_FORBIDDEN = ("aerobat_gym.studies",)


def offences(
    files: list[Path], forbidden: tuple[str, ...], module: str | None = None
) -> dict[str, list[str]]:
    """{file: forbidden modules it imports} for the files that import any."""
    found = {
        path.name if module else str(path.relative_to(ROOT)): sorted(
            n for n in imported_modules(path, module)
            if any(n == bad or n.startswith(bad + ".") for bad in forbidden)
        )
        for path in files
    }  # fmt: skip
    return {file: names for file, names in found.items() if names}


@pytest.mark.parametrize("layer", sorted(FORBIDDEN_IMPORTS))
def test_layer_source_imports_nothing_above_it(layer: str) -> None:
    files = layer_files(layer)
    assert files, f"aerobat_gym/{layer} has no .py files: update FORBIDDEN_IMPORTS"
    assert offences(files, FORBIDDEN_IMPORTS[layer]) == {}


def test_agents_never_import_a_study() -> None:
    files = sorted((ROOT / "agents").rglob("*.py"))
    files += [ROOT / name for name in ("train.py", "evaluate.py", "sweep.py")]
    assert offences([f for f in files if f.exists()], AGENTS_FORBIDDEN) == {}


def test_the_check_catches_a_forbidden_import(tmp_path: Path) -> None:
    """The scan is not vacuous: a planted upward import is found, relative or absolute."""
    bad = tmp_path / "planted.py"
    bad.write_text("from ..envs import core\nimport aerobat_gym.control.pitch\nimport math\n")
    found = offences([bad], FORBIDDEN_IMPORTS["physics"], module="aerobat_gym.physics.planted")
    assert found == {
        "planted.py": [
            "aerobat_gym.control.pitch", "aerobat_gym.envs", "aerobat_gym.envs.core",
        ]
    }  # fmt: skip
