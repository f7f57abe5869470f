"""`bestiary mutate`, `crossover`, `graft`, `evolve` and `part`."""

from __future__ import annotations

from pathlib import Path


def add_commands(sub) -> dict:
    """mutate, crossover, graft, evolve and part; the work is in bestiary/evolution.py."""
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
    return {name: _evolution(name) for name in ("mutate", "crossover", "graft", "evolve",
                                                "part")}


def _evolution(name: str):
    def run(args) -> int:
        from bestiary import evolution

        return getattr(evolution, f"cmd_{name}")(args)
    return run
