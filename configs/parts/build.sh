#!/usr/bin/env bash
# Rebuilds the starter part library in this folder from the example genomes and the two
# source genomes beside this script, with bestiary's own commands (deterministic: the same
# library every time). Run from the repository root:  bash configs/parts/build.sh
set -euo pipefail
B="${BESTIARY:-.venv/bin/bestiary}"
L=configs/parts
S=$L/sources
EX=configs/examples
rm -rf "$L/body" "$L/head" "$L/arm" "$L/leg" "$L/tail" "$L/index.toml"
save() { "$B" part save "$@" --library "$L" >/dev/null; }
# bodies: every limb, neck and tail cut off becomes a socket
save $EX/lizard.toml --joint pelvis --kind body --name body_lizard
save $EX/hydra.toml  --joint pelvis --kind body --name body_hydra
save $S/insect.toml  --joint pelvis --kind body --name body_insect
save $S/ape.toml     --joint pelvis --kind body --name body_ape
# limbs, heads and tails (stored as the left side; sockets mirror them)
save $EX/lizard.toml --joint front_hip     --kind leg  --name leg_lizard
save $EX/hydra.toml  --joint leg1_hip      --kind leg  --name leg_mammal
save $S/insect.toml  --joint leg1_hip      --kind leg  --name leg_insect
save $EX/hydra.toml  --joint arm1_shoulder --kind arm  --name arm_claw
save $S/ape.toml     --joint arm1_shoulder --kind arm  --name arm_ape
save $S/insect.toml  --joint arm1_shoulder --kind arm  --name arm_insect
save $EX/lizard.toml --joint neck          --kind head --name head_lizard
save $EX/hydra.toml  --joint neck2_1       --kind head --name head_hydra
save $S/ape.toml     --joint neck1_1       --kind head --name head_ape
save $EX/lizard.toml --joint tail1         --kind tail --name tail_lizard
save $EX/hydra.toml  --joint tail1_1       --kind tail --name tail_monkey
save $S/insect.toml  --joint tail1_1       --kind tail --name tail_cat
# grown ones: single parts mutated, and the body of an evolved lizard
"$B" part mutate leg_mammal  --seed 3 --as leg_mammal_m3  --library "$L" >/dev/null
"$B" part mutate tail_lizard --seed 7 --as tail_lizard_m7 --library "$L" >/dev/null
"$B" part mutate arm_claw    --seed 2 --as arm_claw_m2    --library "$L" >/dev/null
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$B" evolve $EX/lizard.toml --generations 4 --population 6 --seed 11 -o "$tmp" >/dev/null
# the fittest member that kept all its parts (variety also rewards cut-off limbs)
best=$(python3 - "$tmp" "$EX/lizard.toml" <<'PY'
import json, sys, tomllib
from pathlib import Path
folder, seed = Path(sys.argv[1]), sys.argv[2]
joints = lambda path: len(tomllib.loads(Path(path).read_text())["joints"])
whole = [r for r in json.loads((folder / "lineage.json").read_text())
         if joints(folder / f"{r['name']}.toml") >= joints(seed)]
print(whole[0]["name"])
PY
)
save "$tmp/$best.toml" --joint pelvis --kind body --name body_evolved
"$B" part list --library "$L"
