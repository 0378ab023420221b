"""What an evaluation flies: the paper's controller and trained run folders, on their envs."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aerobat_gym._files import load_json
from agents.errors import ConfigError
from agents.frame_stack import frame_stack, push_frame, stacked_space
from agents.model_io import LoadError
from agents.stats import StatsError

BASELINE_LABEL = "baseline (paper eq. 8)"
#: AttitudeHold: eq. (8) on every FDC plus our roll term (agents/baseline.py); the paper's
#: controller holds pitch only, so the target does not apply there.
BASELINE_ROLL_LABEL = "baseline (eq. 8 + roll term, ours)"
BASELINE_GROUP = "baseline"
PPO_GROUP = "PPO"


def paper_controller_applies(env) -> bool:
    """The paper's controller (eq. 8, pitch only) is the whole baseline on this task: every
    task but those that also hold roll (AttitudeHold)."""
    return not env.unwrapped.task.hold_roll


def baseline_is_judged(env_id: str, label: str) -> bool:
    """Whether a task's target verdict compares PPO with its baseline row ``label``: always
    for the paper's controller; for eq. 8 plus our roll term (AttitudeHold) from v2 on, whose
    target names that controller (docs/evaluation.md), and not on v1, where it is a
    reference row only."""
    if label == BASELINE_LABEL:
        return True
    version = env_id.rpartition("-v")[2]
    return label == BASELINE_ROLL_LABEL and version.isdigit() and int(version) >= 2


def make_env(env_id: str, env_kwargs: dict, where: str, **kwargs):
    """``gym.make`` with the env_kwargs of a run's config; ConfigError names them if refused."""
    import gymnasium as gym

    try:
        return gym.make(env_id, **env_kwargs, **kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            f"{where}: env_kwargs {env_kwargs} are not accepted by {env_id}: {exc}"
        ) from None


def make_vector_env(env_id: str, env_kwargs: dict, where: str, num_envs: int):
    """The registered vector env of ``env_id`` with ``num_envs`` rows and a run's env_kwargs
    (``gym.make_vec``, ``vector_entry_point``), whose row i is the single env of
    :func:`make_env` seeded alike, bit for bit: it steps its rows with the serial kernel, the
    compiled code the single env runs (the threaded one is compiled on its own), so the
    evaluation compiles nothing more than a single env does.

    Raises:
        ConfigError: the env refuses the env_kwargs (named).
    """
    import gymnasium as gym

    try:
        return gym.make_vec(
            env_id,
            num_envs=num_envs,
            vectorization_mode="vector_entry_point",
            parallel=False,
            **env_kwargs,
        )
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            f"{where}: env_kwargs {env_kwargs} are not accepted by {env_id}: {exc}"
        ) from None


def training_seeds(config: Mapping[str, Any], meta: Mapping[str, Any] | None) -> set[int]:
    """Episode seeds a run's training and its evaluations reset with (agents/training.py).

    Each session resets its n_envs robots with s + i, s its session seed
    (:func:`agents.training.session_seed` of the run's seed and the step it began at: 0, or the
    checkpoint a resume loaded, meta.json's ``num_timesteps`` minus ``steps_this_session`` of
    each session), and every evaluation during training resets its one robot with
    :data:`agents.training.EVAL_SEED_OFFSET` + seed. Later episodes continue those generators
    and take no seed.

    Args:
        config: the run's config.yaml (``seed``, ``hyperparams.n_envs``).
        meta: its meta.json (None or malformed: the first session's seeds only).
    """
    from agents.training import EVAL_SEED_OFFSET, session_seed

    seed, n = int(config["seed"]), int(config["hyperparams"]["n_envs"])
    starts = {0}
    try:
        assert meta is not None
        for session in [*meta.get("history", []), meta]:
            starts.add(int(session["num_timesteps"]) - int(session["steps_this_session"]))
    except (KeyError, TypeError, ValueError, AttributeError, AssertionError):
        pass
    seeds = {session_seed(seed, s) for s in starts if s >= 0}
    return {EVAL_SEED_OFFSET + seed} | {s + i for s in seeds for i in range(n)}


class RunPolicy:
    """A trained run folder: its PPO model and frozen normalization statistics, loaded without
    unpickling (``trust_pickle`` allows old runs' pickles; see agents/model_io.py).

    A run that stacks frames (``frame_stack`` N > 1, :mod:`agents.frame_stack`) acts on its
    last N normalized observations, which :meth:`predict` carries as its ``state``: pass the
    returned state back at every step of an episode, and None (or ``episode_start``) at its
    first. :attr:`observation_space` is the env's, of one observation; the model's is N times
    as wide.

    Args:
        run_dir: the run folder.
        which: ``"best"`` (falls back to the final model when there is none) or ``"final"``.
        trust_pickle: allow files that need pickle (they can run code).
        allow_foreign_env: accept a config naming a task of another package.

    A run may be training while it is evaluated: its trainer then prunes old checkpoints. The
    model and statistics are loaded from one checkpoint; if it is pruned midway, both are
    loaded again from the newest complete one (at most :data:`LOAD_ATTEMPTS` times).

    Raises:
        ConfigError, LoadError, StatsError: bad config, model or statistics (named).
    """

    #: checkpoints tried in turn when each is pruned while being loaded
    LOAD_ATTEMPTS = 5

    def __init__(
        self,
        run_dir: Path,
        which: str = "best",
        trust_pickle: bool = False,
        allow_foreign_env: bool = False,
    ) -> None:
        from agents.runs import RunFolder
        from agents.zoo import is_zoo_run

        #: what to print about the evaluation of this run
        self.notes: list[str] = []
        self.zoo: Any = None
        if is_zoo_run(run_dir):
            self._init_zoo(Path(run_dir), which, trust_pickle, allow_foreign_env)
            return
        folder = RunFolder(run_dir)
        self.run_dir = folder.path
        self.config = folder.config(allow_foreign_env)
        hp = self.config["hyperparams"]
        self.env_kwargs = dict(hp.get("env_kwargs") or {})
        #: what the training robots flew on top of env_kwargs (noise, randomization)
        self.train_env_kwargs: dict[str, Any] = dict(hp.get("train_env_kwargs") or {})
        env = make_env(self.config["env_id"], self.env_kwargs, f"{self.run_dir}/config.yaml")
        self.observation_space, self.action_space = env.observation_space, env.action_space
        env.close()
        self.frame_stack = frame_stack(hp)
        for attempt in range(self.LOAD_ATTEMPTS):
            ck = folder.model_for_evaluation(which)
            try:
                self._load(ck, hp, trust_pickle)
                break
            except (LoadError, StatsError, ConfigError):
                if ck.path.is_dir() or attempt + 1 == self.LOAD_ATTEMPTS:
                    raise  # the file itself is bad, not pruned under us
        self.model_path = ck.model
        self.num_timesteps = ck.num_timesteps

    def _init_zoo(
        self, run_dir: Path, which: str, trust_pickle: bool, allow_foreign_env: bool
    ) -> None:
        """An rl-zoo3 run folder (:func:`agents.zoo.read_zoo_run`): its final model, loaded
        without unpickling, and its ``vecnormalize.pkl``, a pickle, only with
        ``trust_pickle``. The zoo overwrites that file at the end of training, so it belongs to
        the final model, and the final model is the one evaluated."""
        from agents.model_io import load_ppo, model_num_timesteps
        from agents.stats import NormStats
        from agents.zoo import read_zoo_run

        zoo = read_zoo_run(run_dir, allow_foreign_env)
        hp = zoo.hyperparams
        if zoo.stats is not None and not trust_pickle:
            raise StatsError(
                f"{run_dir} is an rl-zoo3 run: its statistics {zoo.stats} are a pickle, and "
                "loading a pickle can run code; pass --trust-pickle if you trust this run"
            )
        self.zoo, self.run_dir = zoo, zoo.path
        self.num_timesteps = model_num_timesteps(zoo.model)
        self.config = zoo.config(self.num_timesteps)
        self.env_kwargs = dict(hp.get("env_kwargs") or {})
        self.train_env_kwargs = {}
        env = make_env(zoo.env_id, self.env_kwargs, f"{zoo.path} (its config.yml)")
        self.observation_space, self.action_space = env.observation_space, env.action_space
        env.close()
        self.frame_stack = frame_stack(hp)
        self.model = load_ppo(
            zoo.model,
            hp,
            stacked_space(self.observation_space, self.frame_stack),
            self.action_space,
            trust_pickle=trust_pickle,
            stand_ins={"learning_rate": hp.get("learning_rate", 3e-4)},
        )
        self.model_path = zoo.model
        self.stats = None
        if zoo.stats is not None:
            self.stats = NormStats.from_pickle(zoo.stats, self.num_timesteps)
            if self.stats.obs_mean.shape != self.observation_space.shape:
                raise StatsError(
                    f"{zoo.stats} normalizes observations of shape {self.stats.obs_mean.shape}; "
                    f"the run's env has {self.observation_space.shape}"
                )
        if which == "best" and zoo.best_model is not None:
            self.notes.append(
                f"note: {run_dir} is an rl-zoo3 run; its final model {zoo.model.name} is "
                "evaluated (its vecnormalize.pkl belongs to that model, not to best_model.zip)"
            )

    def _load(self, ck, hp: Mapping[str, Any], trust_pickle: bool) -> None:
        from agents.model_io import load_ppo
        from agents.runs import load_stats

        self.model = load_ppo(
            ck.model,
            hp,
            stacked_space(self.observation_space, self.frame_stack),
            self.action_space,
            trust_pickle=trust_pickle,
        )
        self.stats = None
        if hp.get("normalize"):
            if ck.stats is None:
                raise ConfigError(f"{ck.path} holds no normalization statistics for {ck.model}")
            self.stats = load_stats(ck.stats, ck.num_timesteps, trust_pickle)
            if self.stats.obs_mean.shape != self.observation_space.shape:
                raise StatsError(
                    f"{ck.stats} normalizes observations of shape {self.stats.obs_mean.shape}; "
                    f"the run's env has {self.observation_space.shape}"
                )

    def training_seeds(self) -> set[int]:
        """Episode seeds the run's training and its evaluations reset with
        (:func:`training_seeds` of its config and meta.json; for a zoo run
        :func:`agents.zoo.training_seeds`)."""
        if self.zoo is not None:
            from agents.zoo import training_seeds as zoo_seeds

            return zoo_seeds(self.zoo)
        try:
            meta = load_json(self.run_dir / "meta.json", what="run metadata")
        except ValueError:
            meta = None
        return training_seeds(self.config, meta)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """Actions for observation(s) (obs_dim,) or (n, obs_dim); returns (actions, state).

        Each observation is normalized, then (``frame_stack`` > 1) pushed onto ``state``, the
        (..., frame_stack * obs_dim) stack of the previous call (None: an episode's first
        step; ``episode_start``, (n,) booleans, zeroes the rows whose episode starts now),
        which comes back as the new state: what ``VecNormalize`` then ``VecFrameStack`` feed
        the policy in training.

        Row i of an (n, obs_dim) batch gets exactly the action that row alone gets, bit for
        bit (:meth:`_act_rows`): the evaluation flies many episodes as one batch and records
        what it would record one episode at a time."""
        obs = np.asarray(observation, dtype=np.float64)
        if self.stats is not None:
            obs = self.stats.normalize_obs(obs)
        obs = obs.astype(np.float32)
        if self.frame_stack == 1:
            if obs.ndim == 1:
                return self.model.predict(obs, state, episode_start, deterministic)
            return self._act_rows(obs, deterministic), state
        stack = push_frame(state, obs, self.frame_stack, episode_start)
        if stack.ndim == 1:
            action, _ = self.model.predict(stack, None, None, deterministic)
        else:
            action = self._act_rows(stack, deterministic)
        return action, stack

    def _act_rows(self, inputs: np.ndarray, deterministic: bool) -> np.ndarray:
        """(n, act_dim) float32 actions of (n, model_obs_dim) float32 policy inputs, row i
        exactly ``model.predict(inputs[i])``.

        The network runs once per row, on a batch of one, as for a single observation: torch
        does not compute the product of a (1, k) matrix as row i of an (n, k) one (another
        kernel, which sums in another order), so row i of one batched forward pass differs
        from the same row alone in the last bits (up to about 7e-7 on a 128-wide policy), and
        through the flight's chaos in the episode.

        A deterministic PPO ``MlpPolicy`` (diagonal Gaussian, unsquashed: every run trained
        here) runs the steps of ``model.predict`` that compute its action, the actor's layers
        and the clip to the action box, without the rest (checks, the distribution object),
        which took half the time per row; other policies go through ``model.predict`` row by
        row."""
        import torch
        from gymnasium import spaces
        from stable_baselines3.common.distributions import DiagGaussianDistribution
        from stable_baselines3.common.policies import ActorCriticPolicy, BaseModel

        policy = self.model.policy
        plain = (
            type(policy) is ActorCriticPolicy
            and type(policy.action_dist) is DiagGaussianDistribution
            and not policy.squash_output
            and isinstance(policy.action_space, spaces.Box)
        )
        if not (deterministic and plain):
            return np.stack([self.model.predict(x, None, None, deterministic)[0] for x in inputs])
        policy.set_training_mode(False)
        box = policy.action_space
        shape = policy.observation_space.shape
        means = []
        with torch.no_grad():
            for x in inputs:
                # as BaseModel.obs_to_tensor: a copy of the row, shaped as a batch of one
                obs = torch.as_tensor(np.array(x).reshape((1, *shape)), device=policy.device)
                features = BaseModel.extract_features(policy, obs, policy.pi_features_extractor)
                mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
                means.append(mean.cpu().numpy())
        # the deterministic action of a diagonal Gaussian is its mean (``mode()``)
        return np.clip(np.concatenate(means).reshape((-1, *box.shape)), box.low, box.high)


def policy_labels(runs: list[Path]) -> list[str]:
    """``PPO <folder name>``, with as many parent folders as it takes to tell runs apart."""
    parts = [Path(r).resolve().parts for r in runs]
    for k in range(1, max((len(p) for p in parts), default=1) + 1):
        labels = ["/".join(p[-k:]) for p in parts]
        if len(set(labels)) == len(labels):
            break
    return [f"{PPO_GROUP} {label}" for label in labels]


@dataclass
class Entry:
    """One policy of a task's evaluation.

    Attributes:
        label: its row in the tables (``"baseline (paper eq. 8)"``, ``"PPO seed0"``).
        group: rows of one group (the runs of one method: training seeds) are also
            aggregated together.
        policy: a :class:`RunPolicy`, or None for the paper's controller (built per env).
        run: the run folder (None for the baseline).
        shipped: the run is the one shipped (the best seed of a shipped task).
    """

    label: str
    group: str
    policy: RunPolicy | None = None
    run: Path | None = None
    shipped: bool = False
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def baseline(cls, paper: bool = True) -> Entry:
        """The baseline's entry: the paper's controller, or (``paper=False``, AttitudeHold) its
        extension with a roll term."""
        return cls(BASELINE_LABEL if paper else BASELINE_ROLL_LABEL, BASELINE_GROUP)


@dataclass
class TaskJob:
    """The policies to evaluate on one task, baseline first if present."""

    env_id: str
    entries: list[Entry]

    def groups(self) -> dict[str, list[Entry]]:
        """Entries by group, in order of first appearance."""
        out: dict[str, list[Entry]] = {}
        for e in self.entries:
            out.setdefault(e.group, []).append(e)
        return out


def load_runs(
    env_id: str,
    runs: list[Path],
    which: str,
    trust_pickle: bool,
    *,
    baseline: bool,
    shipped: str | None = None,
    labels: list[str] | None = None,
    allow_foreign_env: bool = False,
) -> tuple[TaskJob, list[str]]:
    """A task's job: the baseline (if asked) and every run, each checked against the task.

    Args:
        env_id: the task evaluated.
        runs: run folders (trained on ``env_id``, or on a task with the same spaces).
        which: ``"best"`` or ``"final"`` model of each run.
        trust_pickle: see :class:`RunPolicy`.
        baseline: include the paper's controller.
        shipped: the run folder name of the shipped run (its label gets "(shipped)").
        labels: row labels of the runs (default :func:`policy_labels`).
        allow_foreign_env: accept runs whose config names a task of another package.

    Returns:
        The job and notes to print (runs trained on another task).

    Raises:
        ConfigError, LoadError, StatsError: a run that does not load or does not fit the task.
    """
    entries = []
    if baseline:
        env = make_env(env_id, {}, "the baseline")
        entries.append(Entry.baseline(paper_controller_applies(env)))
        env.close()
    notes = []
    for run, label in zip(runs, labels or policy_labels(runs), strict=True):
        pol = RunPolicy(run, which, trust_pickle, allow_foreign_env)
        env = make_env(env_id, pol.env_kwargs, f"{run}/config.yaml")
        spaces = {"observation": env.observation_space, "action": env.action_space}
        env.close()
        for what, space in spaces.items():
            want = getattr(pol, f"{what}_space").shape
            if want != space.shape:
                raise ConfigError(
                    f"{run} was trained on {pol.config['env_id']} with {what}s of shape "
                    f"{want}; {env_id} has {what}s of shape {space.shape}"
                )
        notes += pol.notes
        if pol.config["env_id"] != env_id:
            notes.append(
                f"note: {run} was trained on {pol.config['env_id']}, evaluated on {env_id}"
            )
        is_shipped = shipped is not None and Path(run).name == shipped
        entries.append(
            Entry(
                label + (" (shipped)" if is_shipped else ""),
                PPO_GROUP,
                pol,
                Path(run),
                is_shipped,
                pol.env_kwargs,
            )
        )
    return TaskJob(env_id, entries), notes
