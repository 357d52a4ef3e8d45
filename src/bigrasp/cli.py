"""The `bigrasp` command.

This module is the application's edge: it composes the Hydra configuration and launches the
Prefect flows, importing both lazily inside the commands. The rest of ``bigrasp`` never imports
prefect, hydra or omegaconf (a test checks it).
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from collections.abc import Sequence

from .errors import InputError

COMMANDS = {
    "prepare": "build a dataset (the embedded default, or data=meshes data.path=DIR)",
    "run": "the main job on the embedded default data",
    "predict": "contacts (and optionally grasps and a lift test) for your meshes",
    "bench": "performance figures as JSON",
}


def offline_prefect_env() -> None:
    """Prefect on an offline laptop: no analytics, a patient ephemeral server, our loggers shown."""
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("DO_NOT_TRACK", "1")
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "90")
    os.environ.setdefault("PREFECT_LOGGING_EXTRA_LOGGERS", "bigrasp")
    os.environ.setdefault("PREFECT_RESULTS_PERSIST_BY_DEFAULT", "true")
    os.environ.setdefault("MLFLOW_ENABLE_ASYNC_LOGGING", "false")
    os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bigrasp", description="Bimanual grasp planning from human preference.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in ("prepare", "run", "bench"):
        sp = sub.add_parser(name, help=COMMANDS[name])
        sp.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. data.objects_per_category=3 seed=7")
    pr = sub.add_parser("predict", help=COMMANDS["predict"])
    pr.add_argument("meshes", nargs="+", metavar="MESH")
    pr.add_argument("--out", required=True, help="output folder: DIR/<mesh stem>/contacts.json …")
    pr.add_argument("--model", default=None, help="a model folder, a registry version/alias (default: champion)")
    pr.add_argument("--grasp", action="store_true", help="also synthesise both hands' poses")
    pr.add_argument("--simulate", action="store_true", help="also run the PyBullet lift test (implies --grasp)")
    pr.add_argument("--units", choices=("m", "mm", "auto"), default="auto")
    pr.add_argument("--up", choices=("z", "y"), default="z")
    pr.add_argument("--set", dest="overrides", action="append", default=[],
                    help="a Hydra override for the prediction config (repeatable)")
    return p


def _compose(overrides: Sequence[str]) -> tuple[dict, str]:
    from flows.config import compose

    return compose(list(overrides))


def _print_errors(errors: list[dict]) -> None:
    for e in errors:
        print(f"error: {e['source']}: {e['reason']}", file=sys.stderr)


def cmd_prepare(args) -> int:
    from flows.prepare import prepare_flow

    cfg, yaml = _compose(args.overrides)
    result = prepare_flow(cfg, yaml)
    _summarise_dataset(result)
    _print_errors(result["errors"])
    return 1 if result["errors"] else 0


def _summarise_dataset(result: dict) -> None:
    counts = result.get("counts", {})
    print(f"dataset: {result['root']} ({len(result['specs'])} objects)")
    for cat, c in sorted(counts.items()):
        print(f"  {cat:12s} train {c['train']:3d}  test {c['test']:3d}")
    for p in result.get("pictures", [])[:3]:
        print(f"  picture: {p}")


def cmd_run(args) -> int:
    from flows.pipeline import pipeline_flow

    cfg, yaml = _compose(args.overrides)
    result = pipeline_flow(cfg, yaml)
    for line in result.get("summary", []):
        print(line)
    _print_errors(result.get("errors", []))
    return 1 if result.get("errors") else 0


def cmd_bench(args) -> int:
    from .bench import run_bench

    cfg, _ = _compose(args.overrides)
    print(json.dumps(run_bench(cfg), indent=2))
    return 0


def cmd_predict(args) -> int:
    from flows.predict import predict_meshes

    overrides = list(args.overrides) + [f"data.units={args.units}", f"data.up={args.up}"]
    cfg, yaml = _compose(overrides)
    result = predict_meshes(cfg, args.meshes, args.out, model=args.model,
                            grasp=args.grasp or args.simulate, simulate=args.simulate)
    for p in result["written"]:
        print(f"wrote {p}")
    _print_errors(result["errors"])
    return 1 if result["errors"] else 0


def main(argv: Sequence[str] | None = None) -> int:
    offline_prefect_env()
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    args = _parser().parse_args(argv)
    handler = {"prepare": cmd_prepare, "run": cmd_run, "bench": cmd_bench, "predict": cmd_predict}[args.command]
    try:
        return handler(args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted: completed stages are kept and the next run resumes from them", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
