# bestiary: `make world` builds the default world, `make test` runs the tests.
SHELL := bash
.SHELLFLAGS := -euo pipefail -c
.DEFAULT_GOAL := help
MAKEFLAGS += --no-builtin-rules

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out
JOBS ?= 2
PYTEST_ARGS ?=
# pytest-xdist workers for `make test`; each test file runs whole on one of them. Three on
# two cores: a fifth of the suite waits on worker processes and files (296 s against 320-346 s)
TEST_JOBS ?= 3

help: ## list the targets
	@grep -hE '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-14s %s\n", $$1, $$2}'

# uv installs the pinned dependencies about four times as fast as pip (a clean .venv in 10 s
# against 36 s, bpy in 10 s against about 50). It does not read pip's configuration, so
# PIP_INSTALL hands it the machine's indexes, find-links, constraints and certificate from
# `pip config list`; where uv could not be installed, pip does the install.
UV := $(VENV)/bin/uv
define PIP_INSTALL_PY
import os, shlex, subprocess, sys
python, uv, wanted = sys.argv[1], sys.argv[2], sys.argv[3:]
if not os.access(uv, os.X_OK):
    os.execv(python, [python, "-m", "pip", "install", "--quiet", *wanted])
flags = {"index-url": "--index-url", "extra-index-url": "--extra-index-url",
         "find-links": "--find-links", "constraint": "--constraint"}
listed = subprocess.run([sys.executable, "-m", "pip", "config", "list"], capture_output=True,
                        text=True, check=False).stdout.splitlines()
args, env = ["--index-strategy", "unsafe-best-match"], dict(os.environ)   # as pip weighs them
for line in listed:
    key, _, value = line.partition("=")
    name = key.rsplit(".", 1)[-1]
    for item in (shlex.split(value)[0].split() if value else ()):
        if name == "cert":
            env.setdefault("SSL_CERT_FILE", item)
        elif name in flags and (flags[name], item) not in zip(args[::2], args[1::2]):
            args += [flags[name], item]
# compiled at install, as pip does: else every first import in every test process compiles
os.execve(uv, [uv, "pip", "install", "--quiet", "--compile-bytecode", "--python", python, *args,
              *wanted], env)
endef
export PIP_INSTALL_PY
# $(call PIP_INSTALL,python,arguments): pip install into that python's venv, by uv where it can
PIP_INSTALL = $(BIN)/python -c "$$PIP_INSTALL_PY" $(1) $(UV) $(2)

$(UV):
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet uv==0.13.15 || echo "make: no uv; pip installs instead"
	touch $@

$(STAMP): pyproject.toml constraints.txt | $(UV)
	$(call PIP_INSTALL,$(BIN)/python,-c constraints.txt -e '.[dev]')
	touch $@

venv: $(STAMP) ## create .venv and install bestiary with its pinned dependencies

world: $(STAMP) ## build configs/world.toml into $(OUT)/world/world.usda
	$(BIN)/bestiary world configs/world.toml -o $(OUT) --jobs $(JOBS)

check: $(STAMP) ## build the demo creature and validate it strictly, as CI does
	$(BIN)/bestiary build configs/examples/lizard.toml -o $(OUT)
	$(BIN)/bestiary validate --strict $(OUT)/creatures/lizard/lizard.usda

# the two venvs install side by side (pip is half waiting on files), then lint and the check
test: ## lint, the schema check, then the tests (slow sweeps at CI size)
	$(MAKE) --no-print-directory --jobs=2 --output-sync=target lint schemas-check browser blender
	$(BIN)/python -m pytest -n $(TEST_JOBS) --dist loadfile $(PYTEST_ARGS)

lint: $(STAMP) ## ruff over the package, tests and benchmarks
	$(BIN)/ruff check pipeline tests bench

schemas-check: $(STAMP) ## fail when schemas/usd/creature drifts from its generated files
	$(BIN)/python -m bestiary.usd.schema_gen --check

browser: ## Debian's chromium, for the gallery's browser test (installed when root has apt-get)
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    export DEBIAN_FRONTEND=noninteractive; \
	    apt-get install -y -q chromium >/dev/null 2>&1 || \
	      { apt-get update -q >/dev/null && apt-get install -y -q chromium >/dev/null; }; \
	  else echo "make browser: no chromium and no root apt-get; the browser test is skipped"; fi; }

# Blender as a Python module (bpy, about 950 MB installed, under a minute from a local
# index) in a venv of its own: bpy wants Python 3.11 exactly and numpy < 2
BLENDER_VENV := .venv-blender
$(BLENDER_VENV)/.installed: constraints-blender.txt | $(UV)
	$(PYTHON) -m venv $(BLENDER_VENV)
	$(call PIP_INSTALL,$(BLENDER_VENV)/bin/python,-c constraints-blender.txt bpy)
	touch $@

blender: $(BLENDER_VENV)/.installed ## Blender's bpy in .venv-blender, for the Blender import tests

GALLERY := $(OUT)/gallery
ALL_LOOKS := ["tiger","zebra","leopard","giraffe","hippo","fur","reptile","insect","reaction_diffusion"]
gallery: $(STAMP) ## build the examples and 12 random creatures, and every look on the lizard and 2 more; render docs/gallery/
	$(BIN)/bestiary random --count 12 --seed 21 --prefix random -o $(GALLERY)/genomes --force -q
	$(BIN)/bestiary build configs/examples/*.toml $(GALLERY)/genomes/*.toml -o $(GALLERY) \
	  --jobs $(JOBS) -q >/dev/null
	$(BIN)/bestiary random --count 2 --seed 43 --prefix coats -o $(GALLERY)/coat_genomes --force -q
	cp configs/examples/lizard.toml $(GALLERY)/coat_genomes/lizard_coats.toml
	sed -i '0,/^name = .*/s//name = "lizard_coats"/' $(GALLERY)/coat_genomes/lizard_coats.toml
	$(BIN)/bestiary build $(GALLERY)/coat_genomes/*.toml -o $(GALLERY)/coats --jobs $(JOBS) -q \
	  --set 'texture.looks=$(ALL_LOOKS)' >/dev/null
	$(BIN)/bestiary gallery $(GALLERY) $(GALLERY)/coats -o $(GALLERY)/page --spp 32 --looks \
	  --title "bestiary: the examples, 12 random body plans, and every look on the lizard and two more"
	rm -rf docs/gallery && cp -rL $(GALLERY)/page docs/gallery

docs: $(STAMP) ## rewrite the generated tables in docs/ (config keys, rule codes)
	$(BIN)/python -m bestiary.docgen --write

bench: $(STAMP) ## run the benchmarks; JSON lines on stdout
	$(BIN)/python -m bench.run

clean: ## remove build outputs and caches (keeps .venv and .venv-blender)
	rm -rf $(OUT) .cache .pytest_cache

.PHONY: help venv world check test lint schemas-check browser blender gallery docs bench clean
