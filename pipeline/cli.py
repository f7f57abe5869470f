"""The `bestiary` command line: a thin shell over the library.

Exit codes: 0 clean; 1 validation findings; 2 bad invocation, config, genome or unreadable
input (one line per problem, nothing written); 3 a crashed stage or rule.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from bestiary import __version__
from bestiary.errors import InputError, PipelineError, StageError, environment_problem

log = logging.getLogger("bestiary")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bestiary",
        description="Grow UsdSkel-rigged creatures from genomes, build worlds, validate USD.")
    parser.add_argument("--version", action="version", version=f"bestiary {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def pipeline_options(p):
        p.add_argument("--config", type=Path, metavar="TOML",
                       help="pipeline config (stage list and per-stage tables); default: "
                            "built-in defaults")
        p.add_argument("--set", dest="overrides", action="append", default=[],
                       metavar="STAGE.KEY=VALUE", help="override a config key (repeatable); "
                       "checked like the file itself")

    build = sub.add_parser("build", help="build creature assets from genome files",
                           description="Build each genome into OUT/creatures/<name>/.")
    build.add_argument("genomes", nargs="+", type=Path, metavar="GENOME",
                       help="genome files (.toml or .json): skeleton or bodyplan")
    build.add_argument("-o", "--out", type=Path, default=Path("out"),
                       help="output root (default: out)")
    pipeline_options(build)
    cache_options(build)
    executor_options(build)

    rand = sub.add_parser("random", help="write random body-plan genomes",
                          description="Write N random body plans within Parsley's limits.")
    rand.add_argument("--count", type=int, required=True, help="how many genomes")
    rand.add_argument("--seed", type=int, required=True, help="seed of the random draw")
    rand.add_argument("-o", "--out", type=Path, required=True, help="folder for the genomes")
    rand.add_argument("--prefix", default="random", help="name prefix (default: random)")
    rand.add_argument("--force", action="store_true",
                      help="overwrite existing genome files that differ")

    val = sub.add_parser("validate", help="validate USD files (stock validators + our rules)",
                         description="Validate USD files or folders of them.")
    val.add_argument("paths", nargs="+", type=Path, metavar="PATH")
    val.add_argument("--strict", action="store_true", help="warnings fail too (exit 1)")
    val.add_argument("--format", choices=("text", "json", "junit", "github"), default="text",
                     help="text (default), json, junit (XML, one case per file) or github "
                          "(workflow annotations)")
    val.add_argument("--profile", type=Path, metavar="TOML",
                     help="a validation profile (select/ignore globs and rule options), "
                          "e.g. configs/validation/default.toml")
    val.add_argument("--select", action="append", default=[], metavar="GLOB",
                     help="only these codes (repeatable; adds to the profile's)")
    val.add_argument("--ignore", action="append", default=[], metavar="GLOB",
                     help="skip these codes (repeatable; adds to the profile's)")
    val.add_argument("--variants", choices=("all", "default"), default="all",
                     help="all (default): also check every other combination of an asset's "
                          "lod, animation and look variants, each finding naming its "
                          "selection; default: only the authored selection")

    package = sub.add_parser("package", help="package a creature asset as .usdz",
                             description="Write ASSET (a creature's .usda) and everything it "
                             "uses (payload, textures) into one .usdz with UsdUtils, then "
                             "validate it (UsdzValidators included: 64-byte aligned files, "
                             "nothing outside the package). Nothing is left on failure.")
    package.add_argument("asset", type=Path, metavar="ASSET")
    package.add_argument("-o", "--out", type=Path,
                         help="the package (default: ASSET with .usdz)")

    fix = sub.add_parser("fix", help="apply a safe repair for one rule code",
                         description="Repair what rule CODE finds in PATH: STAGE.002 and "
                         "STAGE.004 (stage metadata), MESH.004 and SKEL.006 (extents), "
                         "SKEL.004 (sort, cap at 4 and normalise weights), SKEL.007 (identity "
                         "bind transforms), STAGE.009 (kind component). By default the "
                         "repair goes into a new layer beside PATH that sublayers it by a "
                         "relative path (.usda, or .usdc for SKEL.004's per-point arrays); "
                         "--in-place edits PATH itself. The repair is validated before it is "
                         "written: when CODE finds nothing, nothing is written (exit 0); when "
                         "problems remain, nothing is written either (exit 1). Never run in "
                         "CI: CI validates, people fix.")
    fix.add_argument("code", metavar="CODE")
    fix.add_argument("path", type=Path, metavar="PATH")
    fix.add_argument("--in-place", action="store_true", help="edit PATH's root layer")
    fix.add_argument("-o", "--out", type=Path,
                     help="the new layer (default: PATH with .fixed before the suffix)")

    world = sub.add_parser("world", help="build a world: species, terrain and population",
                           description="Build OUT/world/world.usda from a world config.")
    world.add_argument("config", type=Path, metavar="WORLD_TOML")
    world.add_argument("-o", "--out", type=Path, default=Path("out"),
                       help="output root (default: out)")
    executor_options(world)
    world.add_argument("--set", dest="overrides", action="append", default=[],
                       metavar="STAGE.KEY=VALUE", help="override a creature pipeline key")
    cache_options(world)

    cache = sub.add_parser("cache", help="show or empty the stage cache",
                           description="The stage cache holds stage outputs as data (JSON, "
                           "numpy arrays, the files themselves), each entry checked against "
                           "its digest on every read and keyed on bestiary's code identity.")
    csub = cache.add_subparsers(dest="cache_command", metavar="ACTION", required=True)
    for action, text in (("info", "where the cache is, its size and entries per stage"),
                         ("clear", "remove every entry")):
        p = csub.add_parser(action, help=text, description=text)
        p.add_argument("--cache-dir", type=Path, metavar="DIR",
                       help="the cache folder (default: $BESTIARY_CACHE_DIR, else the user "
                            "cache folder)")
        if action == "info":
            p.add_argument("--json", action="store_true", help="print JSON")
    sub.add_parser("stages", help="list the registered stages")
    cfg = sub.add_parser("config", help="print the pipeline config")
    cfg.add_argument("--resolved", action="store_true",
                     help="with every default filled in (the default)")
    pipeline_options(cfg)
    explain = sub.add_parser("explain", help="explain a validation rule code")
    explain.add_argument("code")
    completion = sub.add_parser(
        "completion", help="print the shell completion script",
        description="Print a completion script for SHELL. bash: add "
                    "`eval \"$(bestiary completion bash)\"` to ~/.bashrc; zsh: the same in "
                    "~/.zshrc; fish: `bestiary completion fish > "
                    "~/.config/fish/completions/bestiary.fish`.")
    completion.add_argument("shell", choices=("bash", "zsh", "fish"))
    evolution_commands(sub)
    for index, each in enumerate(_every_parser(parser)):
        common_options(each, top=index == 0)
    return parser


def common_options(parser, *, top: bool) -> None:
    """-v and -q, accepted before or after any subcommand (a subcommand's copy leaves the
    value alone unless it is given there)."""
    unset = {} if top else {"default": argparse.SUPPRESS}
    parser.add_argument("-v", "--verbose", action="count", **({"default": 0} | unset),
                        help="-v: INFO lines (stage starts, cache hits and misses, paths); "
                             "-vv: DEBUG and tracebacks")
    parser.add_argument("-q", "--quiet", action="store_true",
                        **({"default": False} | unset),
                        help="no progress lines (warnings and errors still show)")


def _every_parser(parser):
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in dict.fromkeys(action.choices.values()):   # aliases once
                yield from _every_parser(child)


def evolution_commands(sub) -> None:
    """mutate, crossover, graft, evolve and part (pipeline/evolution.py)."""
    def evolve_options(p, out_required=True):
        p.add_argument("--config", type=Path, metavar="TOML",
                       help="operator probabilities and gates (default: configs/evolve.toml)")
        if out_required:
            p.add_argument("-o", "--out", type=Path, required=True,
                           help="folder for the offspring genomes")

    mut = sub.add_parser("mutate", help="mutate a genome (Sims' operators) N times",
                         description="Write N mutants of GENOME, each through the gates, "
                                     "with its lineage recorded.")
    mut.add_argument("genome", type=Path, metavar="GENOME")
    mut.add_argument("--count", type=int, default=1, help="how many mutants (default 1)")
    mut.add_argument("--seed", type=int, required=True, help="seed of the draws")
    mut.add_argument("--asymmetric", action="store_true",
                     help="let mirrored pairs mutate apart (split first)")
    evolve_options(mut)

    cross = sub.add_parser("crossover", help="cross two genomes",
                           description="Swap a segment of A's topological order (a subtree) "
                                       "for the corresponding segment of B's.")
    cross.add_argument("first", type=Path, metavar="A")
    cross.add_argument("second", type=Path, metavar="B")
    cross.add_argument("--count", type=int, default=1, help="how many children (default 1)")
    cross.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    evolve_options(cross)

    gr = sub.add_parser("graft", help="copy or move a subtree from one genome onto another",
                        description="Graft B's subtree at JOINT onto A (at --at, or the best "
                                    "matching joint), at the freest spot on its new parent. "
                                    "Graft a finger onto its own hand for one finger more.")
    gr.add_argument("target", type=Path, metavar="A")
    gr.add_argument("source", type=Path, metavar="B")
    gr.add_argument("--subtree", required=True, metavar="JOINT", help="the subtree's root in B")
    gr.add_argument("--at", metavar="JOINT", help="the new parent in A (default: automatic)")
    gr.add_argument("--move", action="store_true", help="move instead of copy (A is B)")
    gr.add_argument("--name", help="the new genome's name (default: A's name + _graft)")
    evolve_options(gr)

    ev = sub.add_parser("evolve", help="evolve a population from a seed genome",
                        description="Breed GENERATIONS generations of POPULATION genomes by "
                                    "mutation and crossover, keeping the fittest; writes the "
                                    "final population and lineage.json.")
    ev.add_argument("genome", type=Path, metavar="GENOME")
    ev.add_argument("--generations", type=int, default=5, help="generations (default 5)")
    ev.add_argument("--population", type=int, default=8, help="population size (default 8)")
    ev.add_argument("--seed", type=int, default=0, help="seed of the search (default 0)")
    ev.add_argument("--fitness", metavar="MODULE:FUNCTION",
                    help="scores a list of genomes (default: variety, the mean distance to "
                         "the others)")
    evolve_options(ev)

    part = sub.add_parser("part", help="the part library: save, list, mutate",
                          description="Parts are skeleton subtrees (body, head, arm, leg, "
                                      "tail) with sockets on bodies, in a library folder.")
    psub = part.add_subparsers(dest="part_command", metavar="ACTION", required=True)

    def library_option(p, writes: bool):
        p.add_argument("--library", type=Path, metavar="DIR",
                       help=("the library folder to write into (default: your own, "
                             "$BESTIARY_PARTS_DIR or the user data folder)" if writes else
                             "list only this library folder (default: the starter library "
                             "that ships with bestiary, then your own)"))

    save = psub.add_parser("save", help="save a genome's subtree as a part")
    save.add_argument("genome", type=Path, metavar="GENOME")
    save.add_argument("--joint", required=True, help="the part's root joint")
    save.add_argument("--kind", required=True, choices=("body", "head", "arm", "leg", "tail"))
    save.add_argument("--name", required=True, help="the part's name in the library")
    save.add_argument("--cut", action="append", default=[], metavar="JOINT",
                      help="bodies: a subtree to cut off as a socket (repeatable; default: "
                           "every limb, neck and tail)")
    save.add_argument("--replace", action="store_true", help="replace a part of that name")
    library_option(save, writes=True)
    listing = psub.add_parser("list", help="list the library's parts")
    library_option(listing, writes=False)
    pm = psub.add_parser("mutate", help="mutate one part into a new part")
    pm.add_argument("name", help="the part to mutate")
    pm.add_argument("--seed", type=int, required=True)
    pm.add_argument("--as", dest="new_name", help="the new part's name")
    pm.add_argument("--replace", action="store_true", help="replace a part of that name")
    pm.add_argument("--config", type=Path, metavar="TOML", help="operators and gates")
    library_option(pm, writes=True)


def cache_options(parser) -> None:
    parser.add_argument("--no-cache", action="store_true", help="recompute every stage")
    parser.add_argument("--cache-dir", type=Path, metavar="DIR",
                        help="stage cache folder (default: $BESTIARY_CACHE_DIR, else the "
                             "user cache folder, ~/.cache/bestiary on Linux); size limit: "
                             "$BESTIARY_CACHE_MAX_SIZE (default 10G)")


def _cache_dir(args) -> Path | None:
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


def _executor_spec(args):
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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    from bestiary.progress import set_quiet

    parser = _parser()
    _complete(parser)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: 2 for usage errors, 0 for --help
        return int(exc.code or 0)
    level = (logging.WARNING, logging.INFO, logging.DEBUG)[min(args.verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s",
                        stream=sys.stderr, force=True)
    set_quiet(args.quiet)
    if not args.command:
        parser.print_help(sys.stderr)
        return 2
    try:
        return COMMANDS[args.command](args)
    except PipelineError as exc:
        for line in exc.problems:
            sys.stderr.write(f"{line}\n")
        if args.verbose >= 2 and exc.__cause__:
            import traceback
            traceback.print_exception(exc.__cause__)
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("interrupted; nothing half-written was left behind\n")
        return 130
    except OSError as exc:   # a full disk or a read-only folder is the machine's, exit 2
        problem = environment_problem(exc, getattr(args, "out", None))
        if problem is None:
            sys.stderr.write(f"bestiary: internal error: {type(exc).__name__}: {exc}\n")
            return 3
        sys.stderr.write(f"{problem.problems[0]}\n")
        return problem.exit_code
    except Exception as exc:  # a crash is a bug: one line, exit 3; -vv shows the traceback
        sys.stderr.write(f"bestiary: internal error: {type(exc).__name__}: {exc}\n")
        if args.verbose >= 2:
            import traceback
            traceback.print_exc()
        return 3


# ----------------------------------------------------------------------------- commands
def cmd_build(args) -> int:
    from bestiary.cache import StageCache
    from bestiary.executor import failure, run_builds
    from bestiary.genome.formats import load_genome
    from bestiary.progress import Progress, say
    from bestiary.runner import load_pipeline_config, run_iter

    pipeline = load_pipeline_config(args.config, args.overrides)
    genomes, problems = [], []
    for path in args.genomes:
        try:
            genomes.append(load_genome(path))
        except InputError as exc:
            problems += exc.problems
    seen: dict[str, str] = {}
    for genome in genomes:
        if genome.name in seen:
            problems.append(f"{genome.path}: $.name: {genome.name!r} is also the name in "
                            f"{seen[genome.name]}; both would write the same asset")
        seen.setdefault(genome.name, genome.path)
    if problems:
        raise InputError(problems)
    spec = _executor_spec(args)
    cache_dir = _cache_dir(args)
    if spec.kind == "inline":
        cache = StageCache(cache_dir) if cache_dir else None
        total = len(pipeline.stages)
        for genome in genomes:
            for index, result in enumerate(run_iter(genome, pipeline, args.out, cache), 1):
                state = "cached" if result.cached else f"{result.seconds:6.2f} s"
                say(f"[{index}/{total}] {genome.name} {result.name:<9} {state}  "
                    f"{result.summary}")
            sys.stdout.write(f"{args.out / 'creatures' / genome.name / (genome.name + '.usda')}"
                             f"\n")
        return 0
    # in parallel: a line per finished creature; stdout lists the assets in genome order
    progress, built, failed = Progress(len(genomes)), {}, []
    for outcome in run_builds(genomes, pipeline, args.out, cache_dir, spec, progress.note):
        progress.update(outcome)
        (failed.append(outcome) if outcome.error
         else built.__setitem__(outcome.name, args.out / "creatures" / outcome.name /
                                            f"{outcome.name}.usda"))
    for genome in genomes:
        if genome.name in built:
            sys.stdout.write(f"{built[genome.name]}\n")
    if failed:
        raise failure([f"{o.name}: {o.error}" for o in failed], failed)
    return 0


def cmd_random(args) -> int:
    import numpy as np
    import tomli_w

    from bestiary.fileio import write_text_atomic
    from bestiary.genome.bodyplan import random_bodyplan
    from bestiary.genome.formats import check_genome

    problems = []
    if args.count < 1 or args.count > 100_000:
        problems.append(f"--count: {args.count} is outside 1..100000")
    if args.seed < 0:
        problems.append(f"--seed: {args.seed} is negative")
    if not args.prefix.isidentifier():
        problems.append(f"--prefix: {args.prefix!r} is not a plain identifier")
    if args.out.exists() and not args.out.is_dir():
        problems.append(f"{args.out}: $: exists and is not a folder")
    if problems:
        raise InputError(problems)
    rng = np.random.default_rng(args.seed)
    width = max(4, len(str(args.count - 1)))
    planned = []
    for index in range(args.count):
        name = f"{args.prefix}_{args.seed}_{index:0{width}d}"
        plan = random_bodyplan(rng, name)
        check_genome(plan, f"<random {name}>")  # an invalid draw is a bug: fail loudly
        target = args.out / f"{name}.toml"
        text = tomli_w.dumps(plan)
        if target.exists() and not args.force and target.read_text(encoding="utf-8") != text:
            problems.append(f"{target}: $: exists with other contents; use --force to replace")
        planned.append((target, text))
    if problems:
        raise InputError(problems)
    for target, text in planned:
        write_text_atomic(target, text)
        sys.stdout.write(f"{target}\n")
    return 0


def cmd_validate(args) -> int:
    from bestiary.api import check_paths, validation_exit_code
    from bestiary.validators import report

    reports, crashed = check_paths(args.paths, profile=args.profile, select=args.select,
                                   ignore=args.ignore, variants=args.variants, heartbeat=True)
    render = {"text": report.text, "json": report.as_json, "junit": report.junit,
              "github": report.github}[args.format]
    sys.stdout.write(render(reports, args.strict))
    for entry in reports:   # on stderr too, one line each, whatever the format
        if entry.error:
            sys.stderr.write(entry.error + "\n")
    return validation_exit_code(reports, crashed, args.strict)


def cmd_package(args) -> int:
    from bestiary.usd.package import write_usdz

    target = args.out or Path(args.asset).with_suffix(".usdz")
    refused = write_usdz(args.asset, target)
    if refused:
        sys.stdout.write("".join(line + "\n" for line in refused))
        raise StageError(f"package: {target}: the package does not validate; nothing "
                         f"was written")
    sys.stdout.write(f"{target}\n")
    return 0


def cmd_fix(args) -> int:
    from bestiary.validators.fixers import apply_fix

    target, changed = apply_fix(args.code.upper(), args.path, in_place=args.in_place,
                                out=args.out)
    sys.stderr.write(f"{args.code.upper()}: {changed}\n")
    if target is not None:
        sys.stdout.write(f"{target}\n")
    return 0


def cmd_world(args) -> int:
    from bestiary.world import build_world

    spec = _executor_spec(args)
    # the world's own lines (what it holds, what did not fit) on stderr as plain text
    world_log = logging.getLogger("bestiary.world")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(message)s"))
    world_log.addHandler(handler)
    world_log.propagate, level = False, world_log.level
    world_log.setLevel(logging.WARNING if args.quiet else
                       min(logging.INFO, logging.getLogger().level))
    try:
        path = build_world(args.config, args.out, cache_dir=_cache_dir(args),
                           overrides=args.overrides, executor=spec)
    finally:
        world_log.removeHandler(handler)
        world_log.propagate = True
        world_log.setLevel(level)
    sys.stdout.write(f"{path}\n")
    return 0


def cmd_cache(args) -> int:
    import json

    from bestiary.cache import StageCache

    cache = StageCache(_cache_dir(args))
    if args.cache_command == "clear":
        removed = cache.clear()
        sys.stdout.write(f"{cache.root}: removed {removed} entries\n")
        return 0
    info = cache.info()
    if args.json:
        sys.stdout.write(json.dumps(info, indent=2) + "\n")
        return 0
    lines = [f"cache:         {info['root']}",
             f"size:          {_human(info['bytes'])} of {_human(info['max_bytes'])} "
             f"({info['entries']} entries)",
             f"code identity: {info['code_identity']}",
             f"signed:        {'yes (BESTIARY_CACHE_SECRET)' if info['signed'] else 'no'}"]
    lines += [f"  {stage:<10} {row['entries']:>6} entries  {_human(row['bytes']):>9}"
              for stage, row in info["stages"].items()]
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def _human(size: float) -> str:
    if size < 1024:
        return f"{size:.0f} B"
    for unit in ("KB", "MB", "GB"):
        size /= 1024
        if size < 1024 or unit == "GB":
            break
    return f"{size:.1f} {unit}"


def cmd_stages(args) -> int:
    from bestiary.registry import stages

    for spec in stages().values():
        doc = (spec.func.__doc__ or "").strip().splitlines()[0]
        uses = f" uses {list(spec.uses)}" if spec.uses else ""
        sys.stdout.write(f"{spec.name:<10} requires {list(spec.requires)!s:<14} provides "
                         f"{list(spec.provides)!s:<14}{uses}  {doc}\n")
    return 0


def cmd_config(args) -> int:
    import tomli_w

    from bestiary.runner import load_pipeline_config

    pipeline = load_pipeline_config(args.config, args.overrides)
    sys.stdout.write(tomli_w.dumps(pipeline.resolved()))
    return 0


def _complete(parser) -> None:
    """Answer a shell's completion request (argcomplete; returns at once otherwise)."""
    if "_ARGCOMPLETE" not in os.environ:
        return
    import argcomplete

    argcomplete.autocomplete(parser)


def cmd_completion(args) -> int:
    import argcomplete

    sys.stdout.write(argcomplete.shellcode(["bestiary"], shell=args.shell))
    return 0


def cmd_explain(args) -> int:
    from bestiary.validators.base import RULES
    from bestiary.validators.engine import check_stage  # noqa: F401  (registers the rules)

    spec = RULES.get(args.code.upper())
    if spec is not None:
        sys.stdout.write(f"{spec.code} ({spec.severity.name})\n\n{spec.doc}\n")
        return 0
    stock = _stock_validator(args.code)   # what `validate` prints for Pixar's validators
    if stock is None:
        raise InputError(f"explain: {args.code}: no such rule code (bestiary's: "
                         f"{', '.join(sorted(RULES))}; stock ones look like "
                         f"usdGeomValidators:StageMetadataChecker)")
    meta = stock.GetMetadata()
    error = args.code.split(".", 1)[1] if "." in args.code.split(":", 1)[-1] else ""
    lines = [f"{meta.name} (a stock UsdValidation validator"
             + (f"; error {error}" if error else "") + ")", "", meta.doc.strip()]
    if meta.GetKeywords():
        lines += ["", f"keywords: {', '.join(meta.GetKeywords())}"]
    if meta.GetSchemaTypes():
        lines += [f"schema types: {', '.join(map(str, meta.GetSchemaTypes()))}"]
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def _stock_validator(code: str):
    """The stock validator behind a code `validate` prints ("plugin:Validator.ErrorName" or
    "plugin:Validator"), or None."""
    from pxr import UsdValidation

    if ":" not in code:
        return None
    name = code.split(":", 1)[0] + ":" + code.split(":", 1)[1].split(".", 1)[0]
    registry = UsdValidation.ValidationRegistry()
    return registry.GetOrLoadValidatorByName(name) if registry.HasValidator(name) else None


COMMANDS = {"build": cmd_build, "random": cmd_random, "validate": cmd_validate,
            "fix": cmd_fix, "package": cmd_package, "world": cmd_world, "cache": cmd_cache,
            "stages": cmd_stages, "config": cmd_config, "explain": cmd_explain,
            "completion": cmd_completion,
            **{name: (lambda args, name=name: getattr(
                __import__("bestiary.evolution", fromlist=["x"]), f"cmd_{name}")(args))
               for name in ("mutate", "crossover", "graft", "evolve", "part")}}
