"""Model cards (agents/evaluation/cards.py): written from the run files and an evaluation."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from agents.errors import ConfigError
from agents.evaluation.cards import CARD, main, write_card

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "agents" / "trained" / "PitchHold-v1"


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory) -> Path:
    """A 2-episode evaluation of PitchHold-v1's shipped seeds, nominal and with sensor noise
    (the nominal one in ``nominal/``, the robustness table at the top)."""
    from agents.commands.evaluate import main as evaluate

    out = tmp_path_factory.mktemp("eval") / "e"
    argv = ["--shipped", "--env", "Aerobat/PitchHold-v1", "--episodes", "2", "--out", str(out)]
    argv += ["--physics", "nominal", "sensor_noise"]
    assert evaluate([*argv, "--no-progress", "--bootstrap-reps", "200"]) == 0
    return out


def test_a_card_says_what_the_files_and_the_evaluation_hold(tmp_path, evaluation) -> None:
    folder = tmp_path / "PitchHold-v1"
    shutil.copytree(SHIPPED, folder)
    path = write_card(
        folder, evaluation / "nominal", evaluation, notes="- hand-written: flies backward"
    )
    text = path.read_text()
    assert path == folder / CARD
    assert "# Aerobat/PitchHold-v1: PPO, 3 training seeds (model card)" in text
    assert "physics model `paper_2021`" in text and "git `e830ce191eec`" in text
    assert "- training robots: the task as registered (no train_env_kwargs)" in text
    # every seed's budget from its meta.json, the shipped one marked, its best evaluation
    assert "| seed2 (shipped) | 2 | 1,001,472 | 852 |" in text and "-644.82 at 800,000" in text
    assert "learning_rate: 0.0005632959559207648" in text
    # the held-out rows of the report, with intervals, and the verdict line
    for row in ("baseline (paper eq. 8)", "PPO (3 seeds)", "PPO seed0", "PPO seed2 (shipped)"):
        assert f"| {row} |" in text
    assert "held-out episode seeds 1000-1001" in text and "Aerobat/PitchHold-v1: target" in text
    assert "- hand-written: flies backward" in text and "episodes flew to the time limit" in text
    assert 'load_ppo(run / "best/best_model.zip"' in text
    # the held-out physics table of this task
    assert "## Held-out physics" in text and "| nominal |" in text and "| sensor_noise |" in text
    assert 'Path("agents/trained/PitchHold-v1/seed2")' in text


def test_a_resumed_run_names_the_commits_of_all_its_sessions(tmp_path, evaluation) -> None:
    import json

    folder = tmp_path / "PitchHold-v1"
    shutil.copytree(SHIPPED, folder)
    meta_path = folder / "seed1" / "meta.json"
    meta = json.loads(meta_path.read_text())
    first = {**meta, "git": "0123456789abcdef0123", "history": []}
    meta_path.write_text(json.dumps({**meta, "history": [first]}))
    text = write_card(folder, evaluation / "nominal", evaluation).read_text()
    assert "- code: git `0123456789ab`, `e830ce191eec`;" in text


def test_a_report_of_another_task_is_refused(tmp_path, evaluation, capsys) -> None:
    folder = tmp_path / "PitchTrack-v1"
    shutil.copytree(ROOT / "agents" / "trained" / "PitchTrack-v1", folder)
    with pytest.raises(ConfigError, match=r"does not evaluate Aerobat/PitchTrack-v1; it has"):
        write_card(folder, evaluation / "nominal")
    assert main([str(folder), "--report", str(evaluation / "nominal")]) == 2
    assert "does not evaluate Aerobat/PitchTrack-v1" in capsys.readouterr().err
    assert not (folder / CARD).exists()


def test_a_card_names_what_the_training_robots_flew(tmp_path, evaluation) -> None:
    """A run trained with train_env_kwargs says so, and says that the scores are not on them."""
    import yaml

    folder = tmp_path / "PitchHold-v1"
    shutil.copytree(SHIPPED, folder)
    for config in folder.glob("seed*/config.yaml"):
        data = yaml.safe_load(config.read_text())
        data["hyperparams"]["train_env_kwargs"] = {"sensor_noise": {"attitude": 0.03}}
        config.write_text(yaml.safe_dump(data, sort_keys=False))
    text = write_card(folder, evaluation / "nominal", evaluation).read_text()
    assert "- training robots: train_env_kwargs `{'sensor_noise': {'attitude': 0.03}}` on top" in (
        text
    )
    assert "the scores below fly env_kwargs alone" in text
