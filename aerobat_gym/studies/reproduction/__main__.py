"""Command line of the reproduction (``python -m aerobat_gym.studies.reproduction``, also
``python -m aerobat_gym.reproduce``): run, write the outputs, print the table and the paths."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from aerobat_gym.params import MODELS, model_params

from .budgets import BUDGETS, for_model
from .report import (
    EXIT_REFUSED,
    default_out_dir,
    existing_outputs,
    side_by_side,
    table_markdown,
    targets_markdown,
    write_outputs,
)
from .run import progress_total, run_reproduction


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog or "python -m aerobat_gym.studies.reproduction",
        description="Reproduce the paper's pitch stabilization (zero path, eq. 8 gains by "
        "eq. 9, target pitch, limit cycle) and compare with the paper.",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default results/reproduce-YYYYmmdd-HHMMSS)",
    )
    parser.add_argument(
        "--budget",
        choices=tuple(BUDGETS),
        default="fast",
        help="tiny: smoke test; fast: the shipped values, no optimization "
        "(default); full: both optimizations",
    )
    parser.add_argument("--seed", type=int, default=0, help="optimizer seed (default 0)")
    parser.add_argument(
        "--model",
        choices=tuple(MODELS),
        default="paper_2021",
        help="the robot: paper_2021 (the paper's, the v1 tasks', default) or as_built (the "
        "default parameters, the v2 tasks')",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="overwrite an earlier reproduction in the output folder",
    )
    return parser


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    """Command line: run, write the outputs, print the table and the paths.

    ``prog`` names the command in the help and in the recorded command line (the
    ``aerobat_gym.reproduce`` entry point passes its own)."""
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    out_dir = args.out if args.out is not None else default_out_dir()
    clash = existing_outputs(out_dir)
    if clash and not args.force:
        print(
            f"error: output folder {out_dir} already holds a reproduction "
            f"({', '.join(clash)}); pass a new --out, or --force to overwrite it",
            file=sys.stderr,
        )
        return EXIT_REFUSED
    from tqdm import tqdm

    t0 = time.perf_counter()
    b = for_model(BUDGETS[args.budget], args.model)  # the model's search bounds
    bar = tqdm(total=progress_total(b), desc=f"reproduce ({b.name})", unit="step")
    rep = run_reproduction(b, seed=args.seed, params=model_params(args.model), bar=bar)
    command = " ".join([parser.prog, *(sys.argv[1:] if argv is None else argv)])
    paths = write_outputs(rep, out_dir, command=command, wall_time_s=time.perf_counter() - t0)
    bar.update()
    bar.close()
    wall = time.perf_counter() - t0
    print(table_markdown(side_by_side(rep)))
    print(f"\nTargets ({rep.targets_met} of {len(rep.targets)} met):")
    print(targets_markdown(rep))
    print(f"\nreproduction ({args.budget}) took {wall:.1f} s; wrote:")
    for path in paths.values():
        print(f"  {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
