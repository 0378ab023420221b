"""``python -m aerobat_gym.viewer`` (or ``aerobat-view``): fly a task, then watch it in a browser.

Examples::

    python -m aerobat_gym.viewer                                  # PitchHold-v1, eq. (8)
    python -m aerobat_gym.viewer --env Aerobat/GustRejection-v1 --seed 1000
    python -m aerobat_gym.viewer --model as_built                  # feathered plates
    python -m aerobat_gym.viewer --policy shipped                  # the task's shipped PPO
    python -m aerobat_gym.viewer --policy runs/Aerobat_PitchHold-v1/seed0
    python -m aerobat_gym.viewer --save flight.npz --no-serve      # record only
    python -m aerobat_gym.viewer --flight flight.npz               # watch a recorded flight

The flight is recorded first (one episode, a pose per control step), then served at
``http://HOST:PORT`` until Ctrl-C. It needs viser (``pip install aerobat_gym[viewer]``); a
shipped or trained agent needs the ``train`` extra.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from aerobat_gym.viewer.flight import Flight, record_flight

MODELS = ("paper_2021", "as_built")
MAX_SEED = 2**32 - 1
SHIPPED = Path(__file__).resolve().parent.parent.parent / "agents" / "trained"


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port {text!r} is invalid; valid: 0 to 65535 (0: any)")
    return port


def _seed(text: str) -> int:
    try:
        seed = int(text)
    except ValueError:
        seed = -1
    if not 0 <= seed <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"seed {text!r} is invalid; valid: 0 to {MAX_SEED}")
    return seed


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m aerobat_gym.viewer",
        description="Fly an Aerobat task and watch it in a browser (viser).",
    )
    p.add_argument("--env", default="Aerobat/PitchHold-v1", help="task id (default %(default)s)")
    p.add_argument(
        "--policy", default="baseline",
        help="'baseline' (the paper's controller, eq. 8; AttitudeHold adds its roll term), "
        "'shipped' (the task's shipped PPO agent, agents/trained) or a run folder",
    )  # fmt: skip
    p.add_argument("--seed", type=_seed, default=1000, help="episode seed (default %(default)s)")
    p.add_argument(
        "--model", choices=MODELS, default=None,
        help="AerobatParams preset (default: the task's, paper_2021 for v1 and as_built for v2; "
        "as_built has feathering plates)",
    )  # fmt: skip
    p.add_argument("--flight", type=Path, help="watch this recorded flight (.npz) instead")
    p.add_argument("--save", type=Path, help="also write the recorded flight to this .npz")
    p.add_argument("--host", default="127.0.0.1", help="listen address (default %(default)s)")
    p.add_argument("--port", type=_port, default=8080, help="port (default %(default)s)")
    p.add_argument("--paused", action="store_true", help="start paused")
    p.add_argument(
        "--start", type=float, default=0.0, help="time shown first, s (default %(default)s)"
    )
    p.add_argument("--no-serve", action="store_true", help="record (and --save) only")
    p.add_argument(
        "--trust-pickle", action="store_true",
        help="allow a run whose files need pickle (it can run code)",
    )  # fmt: skip
    return p


def _policy(env, spec: str, env_id: str, trust_pickle: bool):
    """(policy, label) for --policy."""
    if spec == "baseline":
        from agents.baseline import BaselinePolicy

        pol = BaselinePolicy.for_env(env)
        return pol, "eq. (8) + roll term" if pol.per_wing else "eq. (8), the paper's controller"
    from agents.evaluation.policies import RunPolicy

    if spec == "shipped":
        from agents.evaluation.shipped import read_shipped, task_folder

        folder = task_folder(SHIPPED, env_id)
        if not (folder / "shipped.json").is_file():
            raise SystemExit(f"no shipped agent for {env_id}: {folder}/shipped.json is missing")
        shipped = read_shipped(folder)
        run = folder / shipped.best
    else:
        run = Path(spec)
        if not run.is_dir():
            raise SystemExit(
                f"--policy {spec!r} is invalid; valid: 'baseline', 'shipped' or a run folder"
            )
    trained = RunPolicy(run, trust_pickle=trust_pickle)
    if trained.config["env_id"] != env_id:
        raise SystemExit(f"{run} was trained on {trained.config['env_id']}, not {env_id}")
    return trained, f"PPO {run}"


def record(args: argparse.Namespace) -> Flight:
    """Fly the episode of the arguments."""
    import gymnasium as gym

    import aerobat_gym  # noqa: F401  (registers the tasks)

    kwargs = {} if args.model is None else {"model": args.model}
    try:
        env = gym.make(args.env, **kwargs)
    except gym.error.Error as exc:
        raise SystemExit(f"--env {args.env!r} is invalid: {exc}") from None
    from aerobat_gym.envs.base import AerobatEnv

    if not isinstance(env.unwrapped, AerobatEnv):
        env.close()
        raise SystemExit(f"--env {args.env!r} is not an Aerobat task")
    model = env.unwrapped.model  # the task's, or --model's
    try:
        policy, label = _policy(env, args.policy, args.env, args.trust_pickle)
        print(f"flying {args.env} with {label}, seed {args.seed}, model {model} ...",
              flush=True)  # fmt: skip
        return record_flight(env, policy, args.seed, label, model)
    finally:
        env.close()


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.flight is not None:
        flight = Flight.load(args.flight)
    else:
        flight = record(args)
    print(f"{len(flight)} steps, {flight.time[-1]:.2f} s, ended: {flight.ended}", flush=True)
    if args.save is not None:
        print(f"wrote {flight.save(args.save)}", flush=True)
    end = float(flight.time[-1] - flight.time[0])
    if not 0.0 <= args.start <= end:
        print(f"--start {args.start} is invalid; valid: 0 to {end:g} s", file=sys.stderr)
        return 2
    if args.no_serve:
        return 0
    try:
        import viser  # noqa: F401
    except ImportError:
        print("the viewer needs viser: pip install 'aerobat_gym[viewer]'", file=sys.stderr)
        return 2
    from aerobat_gym.viewer.scene import FlightView

    view = FlightView(flight, args.host, args.port, not args.paused, args.start)
    print(f"viewer at http://{args.host}:{view.port} (Ctrl-C stops it)", flush=True)
    try:
        view.play_forever()
    except KeyboardInterrupt:
        pass
    finally:
        view.stop()
    return 0
