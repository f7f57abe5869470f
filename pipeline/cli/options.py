"""Options shared by several commands, and the settings they resolve to."""

from __future__ import annotations

import os
from pathlib import Path

from bestiary.errors import InputError


def pipeline_options(p) -> None:
    p.add_argument("--config", type=Path, metavar="TOML",
                   help="pipeline config (stage list and per-stage tables); default: "
                        "built-in defaults")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="STAGE.KEY=VALUE", help="override a config key (repeatable); "
                   "checked like the file itself")


def cache_options(parser) -> None:
    parser.add_argument("--no-cache", action="store_true",
                        help="recompute every stage and publish again, even what is up to "
                             "date (published by the same inputs, config and code, its "
                             "files unchanged)")
    parser.add_argument("--cache-dir", type=Path, metavar="DIR",
                        help="stage cache folder (default: $BESTIARY_CACHE_DIR, else the "
                             "user cache folder, ~/.cache/bestiary on Linux); size limit: "
                             "$BESTIARY_CACHE_MAX_SIZE (default 10G)")


def cache_dir_of(args) -> Path | None:
    """The absolute cache folder a build uses (None with --no-cache)."""
    from bestiary.api import resolve_cache_dir

    return None if getattr(args, "no_cache", False) else resolve_cache_dir(args.cache_dir or True)


def executor_options(parser) -> None:
    parser.add_argument("--jobs", type=int, default=None,
                        help="parallel creature builds (a local process pool, or the workers "
                             "of a Dask LocalCluster with --executor dask); default: "
                             "$BESTIARY_JOBS, else 1")
    parser.add_argument("--executor", choices=("inline", "processes", "dask"),
                        help="where builds run: inline (this process), processes (a local "
                             "pool of --jobs), dask (a LocalCluster of --jobs workers, or the "
                             "cluster at --scheduler); default: processes when --jobs > 1")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        default=os.environ.get("DASK_SCHEDULER_ADDRESS") or None,
                        help="a running Dask scheduler to send the builds to (default: "
                             "$DASK_SCHEDULER_ADDRESS). Output and cache folders must be on "
                             "a file system the workers share")
    parser.add_argument("--worker-wait", type=float, metavar="SECONDS", default=None,
                        help="with --scheduler: give up (exit 2) when the cluster has had no "
                             "worker for this long (default: $BESTIARY_WORKER_WAIT, else 60)")
    parser.add_argument("--retries", type=int, default=2,
                        help="times a build is retried when its worker dies, times out or "
                             "crashes outside the pipeline (default 2)")
    parser.add_argument("--timeout", type=float, metavar="SECONDS",
                        help="stop a build's worker when the build runs longer than this, "
                             "then retry or report it (default: no limit; in-process builds "
                             "then run in a worker process)")


def executor_spec(args):
    """The ExecutorSpec of a build or world command line, its defaults from the environment
    (BESTIARY_JOBS, DASK_SCHEDULER_ADDRESS, BESTIARY_WORKER_WAIT)."""
    from bestiary.executor import choose

    problems = []

    def from_env(name: str, value, default):
        if value is not None:
            return value
        text = os.environ.get(name, "").strip()
        if not text:
            return default
        try:
            return type(default)(text)
        except ValueError:
            kind = "whole number" if isinstance(default, int) else "number"
            problems.append(f"{name}: {text!r} is not a {kind} (it sets the default of "
                            f"--{name.split('_', 1)[1].lower().replace('_', '-')})")
            return default

    jobs = from_env("BESTIARY_JOBS", args.jobs, 1)
    wait = from_env("BESTIARY_WORKER_WAIT", args.worker_wait, 60.0)
    if problems:
        raise InputError(problems)
    return choose(args.executor, jobs, args.scheduler, args.retries, args.timeout,
                  worker_wait=wait)


