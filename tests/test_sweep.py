"""Sweeps: the search-space file, storage URLs, the pruning hook with
Optuna's pruner, and the command line's errors. Nothing here trains: tests/test_sweep_runs.py
(SQLite) and tests/test_sweep_postgres.py (several workers) do."""

from __future__ import annotations

import copy
import re
from pathlib import Path

import pytest
import yaml

import aerobat_gym  # noqa: F401
from agents.ppo import DEFAULT_HYPERPARAMS, ConfigError, load_hyperparams
from agents.runs import EvalState
from agents.sweep.space import load_space
from agents.sweep.storage import check_url, mask

pytest.importorskip("optuna", reason="sweep.py needs optuna (the train extra)")

ROOT = Path(__file__).resolve().parent.parent
ENV_IDS = [k for k in yaml.safe_load(DEFAULT_HYPERPARAMS.read_text()) if "/" in str(k)]
GOOD_PARAM = "  learning_rate: {type: float, low: 1.0e-4, high: 1.0e-3, log: true}\n"


def _space(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "space.yml"
    path.write_text(text)
    return path


def test_shipped_search_space_fits_every_task() -> None:
    space = load_space()
    assert space.pruner["name"] == "MedianPruner"
    for env_id in ENV_IDS:
        space.check_against(load_hyperparams(env_id), env_id)
    assert {p.name for p in space.params} >= {"learning_rate", "policy_kwargs.net_arch"}


def test_suggest_sets_nested_keys_and_named_choices() -> None:
    from optuna.trial import FixedTrial

    space = load_space()
    base = load_hyperparams("Aerobat/PitchHold-v1")
    before = copy.deepcopy(base)
    fixed = {
        "learning_rate": 1e-4,
        "n_steps": 512,
        "batch_size": 2048,
        "n_epochs": 7,
        "gamma": 0.995,
        "gae_lambda": 0.93,
        "ent_coef": 1e-5,
        "policy_kwargs.log_std_init": -0.5,
        "policy_kwargs.net_arch": "64x64",
    }
    hp = space.suggest(FixedTrial(fixed), base)
    assert hp["learning_rate"] == 1e-4 and hp["n_steps"] == 512 and hp["n_epochs"] == 7
    assert hp["policy_kwargs"]["net_arch"] == {"pi": [64, 64], "vf": [64, 64]}
    assert hp["policy_kwargs"]["log_std_init"] == -0.5
    assert hp["policy_kwargs"]["activation_fn"] == "tanh"  # the rest of the block stays
    assert base == before  # not mutated


@pytest.mark.parametrize(
    ("text", "says"),
    [
        (
            "params:\n  learning_rate: {type: gauss, low: 0, high: 1}\n",
            r"type = 'gauss' is invalid",
        ),
        ("params:\n  learning_rate: {type: float, low: 1.0e-3, high: 1.0e-4}\n", "must be below"),
        (
            "params:\n  learning_rate: {type: float, low: 0.0, high: 1.0, log: true}\n",
            "> 0 with log",
        ),
        ("params:\n  learning_rate: {type: float, low: 1e-5, high: 1.0e-3}\n", "write 1.0e-5"),
        ("params:\n  learning_rate: {type: float, low: 0.1}\n", "high is missing"),
        (
            "params:\n  learning_rate: {type: float, low: 0.1, high: 1, lg: 1}\n",
            r"unknown key\(s\) \['lg'\]",
        ),
        ("params:\n  n_epochs: {type: int, low: 1.5, high: 3}\n", "valid: an integer"),
        ("params:\n  n_steps: {type: categorical, choices: []}\n", "non-empty list"),
        ("params:\n  net: {type: categorical, choices: [1]}\n", "'net' is not a hyperparameter"),
        ("params:\n  n_timesteps: {type: int, low: 1, high: 9}\n", "the study fixes n_timesteps"),
        ("params:\n  gamma.x: {type: float, low: 0.1, high: 0.2}\n", "gamma is not a mapping"),
        (
            "params:\n  policy_kwargs.net_arch: {type: categorical, choices: [[64], [128]]}\n",
            "not plain values; give a mapping",
        ),
        (
            "params:\n  gamma: {type: float, low: 0.9, high: 1.5}\n",
            r"gamma = 1.5 is invalid; valid: a number in \(0, 1\]",
        ),
        ("params: {}\n", "params must map"),
        ("sampler: {name: Nope}\nparams:\n" + GOOD_PARAM, "'Nope' is not an Optuna sampler"),
        (
            "pruner: {name: MedianPruner, n_warmup: 3}\nparams:\n" + GOOD_PARAM,
            r"MedianPruner takes no argument\(s\) \['n_warmup'\]",
        ),
        ("pruner: {name: MedianPruner, n_warmup_steps: -1}\nparams:\n" + GOOD_PARAM, "is refused"),
        ("params:\n  batch_size: {type: categorical, choices: [1000]}\n", "does not divide"),
        ("prams: {}\n", r"unknown key\(s\) \['prams'\]"),
        ("params: [\n", "not valid YAML"),
        ("params: " + "[" * 40 + "]" * 40 + "\n", r"nested too deeply \(over 32 levels\)"),
    ],
)
def test_bad_search_spaces_are_named(tmp_path, text: str, says: str) -> None:
    path = _space(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        space = load_space(path)
        space.check_against(load_hyperparams("Aerobat/PitchHold-v1"), str(path))
    assert re.search(says, str(err.value)), str(err.value)


def test_no_prune_replaces_the_pruner() -> None:
    import optuna

    space = load_space(prune=False)
    assert isinstance(space.make_pruner(), optuna.pruners.NopPruner)


@pytest.mark.parametrize(
    ("url", "says"),
    [
        ("mysql://u@h/db", "is invalid; valid: sqlite:///PATH or postgresql://"),
        ("runs/study.db", "is invalid; valid"),
        ("sqlite://", "a sweep needs a file"),
        ("sqlite:////no/such/folder/x.db", "folder /no/such/folder does not exist"),
        ("postgresql://u:pw@h:port/db", r"'postgresql://u:\*\*\*@h:port/db' is invalid"),
        ("postgresql://u@h", "names no database"),
    ],
)
def test_bad_storage_urls(url: str, says: str) -> None:
    with pytest.raises(ConfigError) as err:
        check_url(url)
    assert re.search(says, str(err.value)), str(err.value)
    assert "pw" not in str(err.value)


def test_postgres_urls_use_psycopg_and_passwords_stay_hidden() -> None:
    pytest.importorskip("psycopg")
    assert check_url("postgresql://u@h/db") == "postgresql+psycopg://u@h/db"
    assert check_url("postgres://u@/db?host=/tmp/s").startswith("postgresql+psycopg://u@/db")
    assert mask("postgresql://u:secret@h:5432/db") == "postgresql://u:***@h:5432/db"
    assert mask("postgresql://u@h/db") == "postgresql://u@h/db"
    from agents.commands.sweep import _command

    line = _command(["--storage", "postgresql://u:secret@h/db", "--storage=postgres://a:b@c/d"])
    assert "secret" not in line and ":b@" not in line and "u:***@h" in line


class _Trial:
    number = 3

    def __init__(self, prune_at: int | None) -> None:
        self.reports: list[tuple[float, int]] = []
        self.prune_at = prune_at

    def report(self, value: float, step: int) -> None:
        self.reports.append((value, step))

    def should_prune(self) -> bool:
        return self.prune_at is not None and self.reports[-1][1] >= self.prune_at


def test_reporter_reports_each_evaluation_at_its_nominal_step_and_prunes() -> None:
    from agents.sweep.worker import EvaluationReporter

    ev, lines = EvalState(), []
    trial = _Trial(prune_at=100)
    rep = EvaluationReporter(trial, ev, eval_freq=50, budget=1000, log=lines.append)
    assert rep._on_step() and trial.reports == []  # no new evaluation: nothing reported
    ev.add(64, [1.0, 3.0], [10, 10])  # a rollout of 64 steps crossed 50: nominal step 50
    assert rep._on_step() and trial.reports == [(2.0, 50)]
    assert rep._on_step() and len(trial.reports) == 1  # the same evaluation only once
    ev.add(128, [-5.0], [10])
    assert rep._on_step() is False  # pruned: training stops
    assert trial.reports[-1] == (-5.0, 100) and rep.pruned_at == 100
    assert lines[-1].endswith("pruned")
    # the evaluation at the end of the budget completes the trial: never pruned
    ev2, trial2 = EvalState(), _Trial(prune_at=0)
    last = EvaluationReporter(trial2, ev2, eval_freq=50, budget=100, log=lines.append)
    ev2.add(100, [1.0], [10])
    assert last._on_step() and last.pruned_at is None and trial2.reports == [(1.0, 100)]


# the command line


def _sweep(argv, capsys) -> tuple[int, str]:
    from sweep import main

    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "error:" in ln]
    assert len(lines) == 1 and "Traceback" not in err, err
    return code, lines[0]


@pytest.mark.parametrize(
    ("extra", "says"),
    [
        (["--storage", "redis://h/0"], "--storage 'redis://h/0' is invalid; valid: sqlite"),
        (["--space", "missing.yml"], "cannot read search space missing.yml"),
        (["--space", "{bad_space}"], r"params.learning_rate: low = 1.0 must be below high"),
        (["--storage", "postgresql://u@/db?host=/no/such/dir"], "cannot open storage postgresql"),
        (
            ["--env", "Aerobat/Nope-v1"],
            r"--env: env_id = 'Aerobat/Nope-v1' is not a task of this package; valid: "
            r"\[.*'Aerobat/PitchHold-v1'.*\]$",
        ),
        (["--timesteps", "100"], "--timesteps 100 is below eval_freq 50000"),
        (["--config", "x"], "--config only applies to --repeat-seeds"),
        (["--trials", "0"], "argument --trials: '0' is invalid; valid: an integer >= 1"),
        (["--n-envs", "0"], "argument --n-envs: '0' is invalid; valid: an integer >= 1"),
        (["--checkpoint-freq", "-1"], "argument --checkpoint-freq: '-1' is invalid; valid: an"),
        (["--seed", "-5"], r"argument --seed: '-5' is invalid; valid: an integer in \[0, 4294"),
        (["--sampler-seed", "x"], "argument --sampler-seed: 'x' is invalid; valid: an integer"),
        (["--device", "foo"], "argument --device: 'foo' is invalid; valid: cpu, cuda, cuda:N"),
        (["--runs-dir", "{a_file}"], r"argument --runs-dir: .* is a file; valid: a folder"),
        (["--device", "cuda:99"], r"--device cuda:99: this machine has \d+ CUDA device\(s\)"),
    ],
)
def test_sweep_bad_input_gives_one_error_line_and_no_folder(tmp_path, capsys, extra, says) -> None:
    if "--storage" in extra and extra[1].startswith("postgresql"):
        pytest.importorskip("psycopg")
    bad = _space(tmp_path, "params:\n  learning_rate: {type: float, low: 1.0, high: 0.5}\n")
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    extra = [{"{bad_space}": str(bad), "{a_file}": str(a_file)}.get(a, a) for a in extra]
    runs = tmp_path / "runs"
    argv = [
        "--env",
        "Aerobat/PitchHold-v1",
        "--study",
        "s",
        "--trials",
        "2",
        "--runs-dir",
        str(runs),
    ]
    code, line = _sweep([*argv, *extra], capsys)
    assert code == 2
    assert re.search(says, line), line
    assert not runs.exists()


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--repeat-seeds", "0", "0"], r"--repeat-seeds \[0, 0\] repeats a seed"),
        (["--repeat-seeds", "0", "--space", "x.yml"], "--space only apply to a search"),
        (["--repeat-seeds", "0", "--config", "nowhere"], "--config nowhere is neither a run"),
        (
            ["--repeat-seeds", "-1", "--env", "Aerobat/PitchHold-v1"],
            r"argument --repeat-seeds: '-1' is invalid; valid: an integer in \[0, 4294967295\]",
        ),
        (["--repeat-seeds", "1"], "give --env ENV_ID or --config"),
        (
            ["--report", "--env", "Aerobat/PitchHold-v1"],
            "no study 's' in .* \\(no study.db there\\)",
        ),
    ],
)
def test_seed_repeat_and_report_errors(tmp_path, capsys, argv, says) -> None:
    runs = tmp_path / "runs"
    code, line = _sweep([*argv, "--study", "s", "--runs-dir", str(runs)], capsys)
    assert code == 2
    assert re.search(says, line), line
    assert not runs.exists()


def test_sweep_refuses_a_folder_that_is_not_a_study(tmp_path, capsys) -> None:
    folder = tmp_path / "runs" / "Aerobat_PitchHold-v1" / "taken"
    folder.mkdir(parents=True)
    (folder / "config.yaml").write_text("a run, not a study\n")
    argv = ["--env", "Aerobat/PitchHold-v1", "--study", "taken", "--trials", "1"]
    code, line = _sweep([*argv, "--runs-dir", str(tmp_path / "runs")], capsys)
    assert code == 2 and "is not a study folder" in line
    assert sorted(p.name for p in folder.iterdir()) == ["config.yaml"]


def test_median_pruner_prunes_a_trial_whose_evaluations_fall_behind() -> None:
    """The reporter with Optuna's own MedianPruner: two trials set the median, a third whose
    first evaluation is far below theirs is pruned there."""
    import optuna

    from agents.sweep.worker import EvaluationReporter

    pruner = optuna.pruners.MedianPruner(n_startup_trials=2, n_warmup_steps=0)
    study = optuna.create_study(direction="maximize", pruner=pruner)

    def run(returns: list[float]) -> EvaluationReporter:
        trial, ev = study.ask(), EvalState()
        rep = EvaluationReporter(trial, ev, eval_freq=100, budget=300, log=lambda line: None)
        for k, value in enumerate(returns, start=1):
            ev.add(100 * k, [value], [10])
            if not rep._on_step():
                study.tell(trial, state=optuna.trial.TrialState.PRUNED)
                return rep
        study.tell(trial, returns[-1])
        return rep

    assert run([-10.0, -8.0, -5.0]).pruned_at is None
    assert run([-12.0, -9.0, -6.0]).pruned_at is None
    assert run([-50.0, -40.0, -30.0]).pruned_at == 100
    states = [t.state.name for t in study.trials]
    assert states == ["COMPLETE", "COMPLETE", "PRUNED"]
    assert study.trials[2].intermediate_values == {100: -50.0}


#: passwords holding every character SQLAlchemy reads as a delimiter, as written in a URL
#: (``@`` and ``%`` URL-encoded, as SQLAlchemy requires; ``/`` and ``:`` both ways) and as
#: the server sees them
PASSWORDS = [
    ("Sup3r/Secret", "Sup3r/Secret"),
    ("Sup3r%2FSecret", "Sup3r/Secret"),
    ("p%40ss%40word", "p@ss@word"),
    ("co:lon:s", "co:lon:s"),
    ("per%25cent%2541", "per%cent%41"),
    ("a%40b%2Fc%3Ad%25e", "a@b/c:d%e"),
]


@pytest.mark.parametrize(("written", "plain"), PASSWORDS)
@pytest.mark.parametrize(
    "template",
    [
        "postgresql://u:{pw}@localhost/optuna?host=/tmp/sock",
        "postgres://u:{pw}@db-host:5432/optuna",
        "postgresql+psycopg://u:{pw}@/optuna?host=/run/pg&sslmode=disable",
    ],
)
def test_mask_hides_passwords_holding_url_delimiters(template, written, plain) -> None:
    from sqlalchemy.engine import make_url

    url = template.format(pw=written)
    assert make_url(url).password == plain  # the URL means this password to SQLAlchemy
    shown = mask(url)
    assert written not in shown and plain not in shown, shown
    assert shown.startswith(template.split("://")[0] + "://u:***@"), shown
    assert make_url(shown).host == make_url(url).host
    assert mask(shown) == shown  # a masked URL (study.yaml's) compares equal to a new mask
    from agents.commands.sweep import _command

    line = _command(["--trials", "2", "--storage", url, f"--storage={url}", "--stor", url])
    assert written not in line and plain not in line, line


@pytest.mark.parametrize(
    "url",
    [
        "postgresql://u:pa@ss@h/db",  # an '@' not encoded: SQLAlchemy would take 'ss@h' as host
        "postgresql://u@h/db?password=hunter2",  # libpq's own parameter
        "postgresq://u:hunter2@h/db",  # an unknown scheme, not parsed
        "postgresql://u:hunter2@h:port/db",  # a bad port, not parsed
    ],
)
def test_passwords_stay_hidden_in_odd_urls_and_their_errors(url: str) -> None:
    shown = mask(url)
    assert "hunter2" not in shown and "pa@ss" not in shown and "ss@h" not in shown, shown
    try:
        check_url(url)
    except ConfigError as exc:
        assert "hunter2" not in str(exc) and "pa@ss" not in str(exc), str(exc)


def test_storage_calls_are_retried_through_an_outage_for_a_bounded_time(monkeypatch) -> None:
    """A storage call failing on its connection is tried again with doubling pauses (capped)
    until it succeeds; after OUTAGE_SECONDS it gives up; any other error is raised at once."""
    from sqlalchemy.exc import IntegrityError, OperationalError

    from agents.sweep import storage

    clock = [0.0]
    monkeypatch.setattr(storage.time, "monotonic", lambda: clock[0])
    monkeypatch.setattr(storage.time, "sleep", lambda s: clock.__setitem__(0, clock[0] + s))
    lines: list[str] = []
    down = OperationalError("SELECT 1", {}, Exception("server closed the connection"))

    def failing(times: int):
        calls = [0]

        def call():
            calls[0] += 1
            if calls[0] <= times:
                raise down
            return "ok"

        return call, calls

    call, calls = failing(4)
    assert storage.with_retries(call, "report", log=lines.append) == "ok"
    assert calls[0] == 5 and clock[0] == pytest.approx(0.5 + 1 + 2 + 4)
    assert "trying again in 0.5 s" in lines[0] and "reachable again" in lines[-1]
    # Optuna's wrapper of SQLAlchemy's error is recognised through its cause
    import optuna

    wrapped = optuna.exceptions.StorageInternalError("commit failed")
    wrapped.__cause__ = down
    assert storage.transient(wrapped)

    clock[0], lines[:] = 0.0, []
    call, calls = failing(10**6)
    with pytest.raises(storage.StorageUnavailable, match="the bound is 300 s"):
        storage.with_retries(call, "tell", log=lines.append)
    assert clock[0] <= storage.OUTAGE_SECONDS
    assert clock[0] > storage.OUTAGE_SECONDS - 2 * storage.MAX_PAUSE
    assert all("giving up after 300 s" in ln for ln in lines)

    clock[0] = 0.0
    dup = IntegrityError("INSERT", {}, Exception("duplicate key"))

    def refused():
        raise dup

    with pytest.raises(IntegrityError):
        storage.with_retries(refused, "tell", log=lines.append)
    assert clock[0] == 0.0


def test_heartbeat_flag_is_checked(capsys) -> None:
    code, line = _sweep(
        ["--env", "Aerobat/PitchHold-v1", "--study", "s", "--trials", "1", "--heartbeat", "0"],
        capsys,
    )
    assert code == 2 and "--heartbeat: '0' is invalid; valid: an integer in [1, 3600]" in line


def test_a_failing_worker_removes_only_a_study_folder_it_found_empty(tmp_path, monkeypatch):
    """A worker that fails to open a study removes the folder only if it found the folder
    empty under the lock; a folder another worker's study is in stays, even if the failing
    worker saw no folder when it started (it was made by the other worker since)."""
    from agents.sweep import study as study_mod

    spec = {"env_id": "Aerobat/PitchHold-v1", "timesteps": 256}
    runs = tmp_path / "runs"
    _, folder, _ = study_mod.open_study(runs, "s", spec, None)
    monkeypatch.setattr(study_mod, "_created_top", lambda path: runs)  # "I made all of it"
    with pytest.raises(ConfigError, match="other settings"):
        study_mod.open_study(runs, "s", {**spec, "timesteps": 512}, None)
    assert (folder / "study.db").is_file() and (folder / "study.yaml").is_file()

    def broken(*args, **kwargs):
        raise ConfigError("refused")

    monkeypatch.setattr(study_mod, "_create_or_load", broken)
    with pytest.raises(ConfigError, match="refused"):
        study_mod.open_study(runs, "new", spec, None)
    assert sorted(p.name for p in folder.parent.iterdir()) == ["s"]  # nothing of 'new' left
    monkeypatch.undo()
    with pytest.raises(ConfigError, match="other settings"):  # the study itself is intact
        study_mod.open_study(runs, "s", {**spec, "timesteps": 512}, None)


def test_a_trial_that_never_had_a_heartbeat_is_failed_not_waited_for(tmp_path) -> None:
    """A trial left RUNNING by a worker that died before its first heartbeat (Optuna's
    heartbeat never fails such a trial) is failed once the grace period has passed, so other
    workers do not wait for it forever; a seed repeat's seed is queued again."""
    import time

    import optuna

    from agents.sweep.storage import open_storage
    from agents.sweep.worker import Worker

    storage = open_storage(f"sqlite:///{tmp_path / 'study.db'}", heartbeat=1)
    study = optuna.create_study(study_name="s", storage=storage, direction="maximize")
    study.enqueue_trial({"seed": 3}, user_attrs={"queued_seed": 3})
    orphan = study.ask()  # taken from the queue, then its worker died
    live = study.ask()
    live.set_user_attr("worker", "host:1")  # a worker's trial: left to the heartbeat
    lines: list[str] = []
    worker = Worker(study, tmp_path, {}, tmp_path, settings={}, log=lines.append, heartbeat=1)
    assert worker.fail_stale() == []  # within the grace period: it may still start
    worker.grace_period = 0
    time.sleep(0.01)
    assert worker.fail_stale() == [orphan.number]
    states = {t.number: t.state.name for t in study.get_trials()}
    assert states[orphan.number] == "FAIL" and states[live.number] == "RUNNING"
    (queued,) = [t for t in study.get_trials() if t.state.name == "WAITING"]
    assert queued.user_attrs["queued_seed"] == 3
    assert queued.system_attrs["fixed_params"] == {"seed": 3}
    assert "seed 3 queued again" in lines[-1]
    assert worker.fail_stale() == []  # once
