"""The package as pip sees it: its metadata, the files the wheel carries, its console scripts,
and (slow) a wheel built, checked, installed into a fresh venv and run from outside the checkout.

The slow test builds from a copy of the sources (setuptools writes its egg-info beside them),
so nothing is ever written into the checkout.
"""

from __future__ import annotations

import importlib
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+; 3.10 has no TOML reader built in

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
PROJECT = PYPROJECT["project"]
#: the project's intended public home, which every project URL and README image points into
HOME = "https://github.com/aerobat-gym/aerobat_gym"
RAW = "https://raw.githubusercontent.com/aerobat-gym/aerobat_gym/main/"
README = (ROOT / "README.md").read_text(encoding="utf-8")
SCRIPTS = {"aerobat-train": "train", "aerobat-evaluate": "evaluate", "aerobat-sweep": "sweep"}


# metadata


def test_version_is_written_once() -> None:
    """pyproject.toml reads the version from the package; CITATION.cff states the same one."""
    import aerobat_gym

    assert "version" not in PROJECT and "version" in PROJECT["dynamic"]
    attr = PYPROJECT["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "aerobat_gym.__version__"
    cff = re.search(r"^version:\s*(\S+)\s*$", (ROOT / "CITATION.cff").read_text(), re.M)
    assert cff is not None and cff.group(1) == aerobat_gym.__version__


def test_project_urls_point_at_the_project_home() -> None:
    urls = PROJECT["urls"]
    assert {"Homepage", "Repository", "Documentation", "Issues"} <= set(urls)
    assert all(u == HOME or u.startswith(HOME + "/") for u in urls.values()), urls


def test_authors_name_someone() -> None:
    authors = PROJECT["authors"]
    assert authors and all(a.get("name") or a.get("email") for a in authors)
    assert not any(re.search(r"todo|placeholder|your name|example", str(a), re.I) for a in authors)


def test_python_classifiers_match_requires_python_and_this_interpreter() -> None:
    """The classifiers list exactly the minor versions from requires-python's floor up to
    the newest one listed, with no gap, and include the interpreter running the suite (CI's):
    moving CI to a new Python fails here until the classifier is added."""
    floor = re.fullmatch(r">=\s*3\.(\d+)", PROJECT["requires-python"])
    assert floor is not None, PROJECT["requires-python"]
    minors = sorted(
        int(m.group(1))
        for c in PROJECT["classifiers"]
        if (m := re.fullmatch(r"Programming Language :: Python :: 3\.(\d+)", c))
    )
    assert minors and minors[0] == int(floor.group(1))
    assert minors == list(range(minors[0], minors[-1] + 1))
    assert sys.version_info.minor in minors, (sys.version_info, minors)


def test_every_package_data_glob_matches_a_file() -> None:
    data = PYPROJECT["tool"]["setuptools"]["package-data"]
    assert set(data) == {"aerobat_gym", "agents"}
    for package, globs in data.items():
        for pattern in globs:
            assert list((ROOT / package).glob(pattern)), f"{package}: {pattern!r} matches nothing"


def test_readme_images_are_raw_urls_of_files_in_the_tree() -> None:
    """A package index renders the README without the repository beside it: every image is an
    absolute URL of a file of this tree on the project's main branch."""
    images = re.findall(r"!\[[^\]]*\]\(([^)\s]+)", README) + re.findall(
        r"<img[^>]*\bsrc=\"([^\"]+)\"", README
    )
    assert images, "the README shows no image: drop this test or the raw-URL habit"
    for url in images:
        assert url.startswith(RAW), f"{url}: not an absolute URL under {RAW}"
        assert (ROOT / url.removeprefix(RAW)).is_file(), f"{url}: no such file in the tree"


# console scripts


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_console_script_is_the_checkout_script(script: str) -> None:
    """Each console script names a main of the package, and the checkout's top-level script
    of the same command calls that very function."""
    target = PROJECT["scripts"][script]
    module_name, func = target.split(":")
    assert module_name == f"agents.commands.{SCRIPTS[script]}" and func == "main"
    main = getattr(importlib.import_module(module_name), func)
    top = importlib.import_module(SCRIPTS[script])  # train.py, evaluate.py, sweep.py
    assert Path(top.__file__).parent == ROOT and top.main is main


@pytest.mark.parametrize(
    ("argv0", "shown"),
    [
        ("/opt/venv/bin/aerobat-train", ["aerobat-train"]),
        ("train.py", ["python", "train.py"]),
        ("../checkout/train.py", ["python", "../checkout/train.py"]),
    ],
)
def test_command_line_names_how_it_was_launched(monkeypatch, argv0, shown) -> None:
    from agents import cli

    monkeypatch.setattr(sys, "argv", [argv0, "--env", "X"])
    assert cli.launcher(argv0) == shown


def test_missing_shipped_agents_say_where_to_get_them(tmp_path, capsys) -> None:
    """An installed package has no agents/trained: --shipped says so and where they are."""
    from agents.commands.evaluate import SHIPPED_SOURCE, main

    missing = tmp_path / "site-packages" / "agents" / "trained"
    assert main(["--shipped", "--agents-dir", str(missing), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"--agents-dir {missing} is not a folder" in err and SHIPPED_SOURCE in err
    assert SHIPPED_SOURCE.startswith(HOME + "/") and not (tmp_path / "o").exists()


# the README's shipped agent in plain Python


def _shipped_agent_snippet() -> str:
    blocks = [b for b in re.findall(r"```python\n(.*?)```", README, flags=re.S) if "NormStats" in b]
    assert len(blocks) == 1, "the README shows the shipped agent in one python block"
    return blocks[0]


def test_readme_shipped_agent_snippet_is_ten_lines() -> None:
    code = [
        ln
        for ln in _shipped_agent_snippet().splitlines()
        if ln.strip() and not ln.startswith(("import ", "from "))
    ]
    assert len(code) <= 11, code  # ten lines and the print


def test_readme_shipped_agent_snippet_drives_the_evaluated_policy(monkeypatch, capsys) -> None:
    """The README's block, exactly as written (from the checkout's root, as a reader runs it),
    flies the policy evaluate.py scores: its model and statistics act as the evaluation's
    loader of the same run does (agents.evaluation.policies.RunPolicy), and what it prints is
    what it did."""
    from agents.evaluation.policies import RunPolicy

    monkeypatch.chdir(ROOT)
    ns: dict = {"__name__": "__readme__"}
    exec(compile(_shipped_agent_snippet(), "README.md", "exec"), ns)
    printed = capsys.readouterr().out.strip().splitlines()
    ended = "crashed" if ns["terminated"] else "to the time limit"
    assert printed == [f"flew {ns['info']['time']:.2f} s, {ended}"]
    assert ns["terminated"] or ns["truncated"]
    assert 0 < ns["info"]["time"] <= 250 * 0.02 + 1e-9  # PitchHold: 5 s at 50 Hz at most

    reference = RunPolicy(ROOT / ns["run"], which="best")
    assert reference.model_path == ROOT / ns["run"] / "best" / "best_model.zip"
    rng = np.random.default_rng(0)
    for obs in [ns["obs"], *rng.normal(0.0, 1.0, (4, *ns["obs"].shape)).astype(np.float32)]:
        ours, _ = ns["model"].predict(ns["stats"].normalize_obs(obs), deterministic=True)
        theirs, _ = reference.predict(obs)
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)


# the wheel, built and run


#: what the copy of the sources leaves out: the checkout's venv, caches and outputs
_NOT_SOURCES = shutil.ignore_patterns(
    ".git", ".venv", "__pycache__", "*.egg-info", "build", "dist", "runs", "results", ".*_cache"
)
#: a training of one rollout of two robots with one evaluation: the smallest budget
TINY_HYPERPARAMS = (
    "Aerobat/PitchHold-v1:\n  n_envs: 2\n  n_steps: 64\n  batch_size: 64\n  n_epochs: 1\n"
    "  eval_freq: 128\n  eval_episodes: 1\n  n_timesteps: 128\n"
    "  policy_kwargs: {net_arch: [16]}\n"
)


def _run(cmd, cwd: Path, env: dict | None = None, timeout: float = 600) -> str:
    r = subprocess.run(
        [str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert r.returncode == 0, f"{cmd} exited {r.returncode}:\n{(r.stdout + r.stderr)[-4000:]}"
    return r.stdout


def _fresh_venv(where: Path) -> Path:
    """A venv without pip or packages of its own that sees this interpreter's installed
    packages (torch, SB3, numba, ...) through a .pth file: pip then installs the wheel
    without downloading anything, and its own site-packages comes first on sys.path, so the
    wheel's aerobat_gym and agents shadow any installed in the environment it sees (an
    editable install's import hooks live in .pth files, which a .pth path does not run)."""
    _run([sys.executable, "-m", "venv", "--without-pip", where], cwd=where.parent)
    python = where / ("Scripts" if os.name == "nt" else "bin") / "python"
    code = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    site = Path(_run([python, "-c", code], cwd=where.parent).strip())
    ours = sysconfig.get_paths()
    (site / "_aerobat_test_parent.pth").write_text(
        "\n".join(dict.fromkeys([ours["purelib"], ours["platlib"]])) + "\n"
    )
    return python


@pytest.mark.slow
def test_wheel_installs_and_trains_outside_the_checkout(tmp_path) -> None:
    """Build wheel and sdist (``python -m build``), ``twine check`` them, install the wheel with
    its train extra into a fresh venv, and from a folder outside the checkout train the
    smallest budget with ``aerobat-train`` and evaluate that run with ``aerobat-evaluate``.

    The kernels compile once into the test's own numba cache (the installed package's folder
    is new, so the checkout's cache cannot serve it): most of this test's minutes."""
    t0 = time.monotonic()
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=_NOT_SOURCES)
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "build", "--outdir", dist, src], cwd=tmp_path)
    (wheel,) = dist.glob("*.whl")
    (sdist,) = dist.glob("*.tar.gz")
    _run([sys.executable, "-m", "twine", "check", "--strict", wheel, sdist], cwd=tmp_path)
    t_build = time.monotonic() - t0

    names = set(zipfile.ZipFile(wheel).namelist())
    for needed in (
        "aerobat_gym/py.typed",
        "aerobat_gym/envs/data/launch_states.npz",
        "agents/commands/train.py",
        "agents/commands/evaluate.py",
        "agents/commands/sweep.py",
        "agents/hyperparams/ppo.yml",
        "agents/hyperparams/ppo_search.yml",
    ):
        assert needed in names, f"the wheel lacks {needed}"
    assert not [n for n in names if n.startswith("agents/trained/")], "shipped models in wheel"
    (entry_points,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
    scripts = zipfile.ZipFile(wheel).read(entry_points).decode()
    for script, module in SCRIPTS.items():
        assert f"{script} = agents.commands.{module}:main" in scripts
    with tarfile.open(sdist) as tf:
        members = {m.split("/", 1)[1] for m in tf.getnames() if "/" in m}
    assert {"train.py", "evaluate.py", "sweep.py", "pyproject.toml", "README.md"} <= members
    assert not [m for m in members if m.startswith("agents/trained/")], "shipped models in sdist"

    python = _fresh_venv(tmp_path / "venv")
    _run([python, "-m", "pip", "install", "--no-index", f"{wheel}[train]"], cwd=tmp_path)
    work = tmp_path / "work"  # outside the checkout: nothing there is importable
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba")
    where = _run([python, "-c", "import aerobat_gym, agents; print(aerobat_gym.__file__, "
                  "agents.__file__)"], cwd=work, env=env)  # fmt: skip
    site = Path(tmp_path / "venv").resolve()
    assert all(Path(p).resolve().is_relative_to(site) for p in where.split()), where

    bin_dir = python.parent
    (work / "tiny.yml").write_text(TINY_HYPERPARAMS)
    t1 = time.monotonic()
    train = [
        bin_dir / "aerobat-train", "--env", "Aerobat/PitchHold-v1", "--hyperparams", "tiny.yml",
        "--runs-dir", "runs", "--name", "tiny", "--no-progress", "--checkpoint-freq", "0",
    ]  # fmt: skip
    _run(train, cwd=work, env=env)
    run = work / "runs" / "Aerobat_PitchHold-v1" / "tiny"
    for f in ("model.zip", "vecnormalize.npz", "config.yaml", "meta.json", "command.txt"):
        assert (run / f).is_file(), f"aerobat-train wrote no {f}"
    assert (run / "command.txt").read_text().startswith("aerobat-train --env")
    t2 = time.monotonic()
    evaluate = [
        bin_dir / "aerobat-evaluate", "--env", "Aerobat/PitchHold-v1", "--runs", run,
        "--episodes", "1", "--bootstrap-reps", "100", "--out", "eval", "--no-progress",
    ]  # fmt: skip
    _run(evaluate, cwd=work, env=env)
    for f in ("report.json", "report.md"):
        assert (work / "eval" / f).is_file(), f"aerobat-evaluate wrote no {f}"
    assert "PPO" in (work / "eval" / "report.md").read_text()
    t3 = time.monotonic()
    print(
        f"build + twine {t_build:.0f} s, venv + install {t1 - t0 - t_build:.0f} s, "
        f"train {t2 - t1:.0f} s, evaluate {t3 - t2:.0f} s, total {t3 - t0:.0f} s"
    )
