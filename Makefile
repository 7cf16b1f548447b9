# The README's two commands: `make demo` and `make test`. Both bootstrap .venv if missing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
WARP_STAMP := $(VENV)/.installed-warp

.PHONY: demo test lint docs clean-venv browser render warp

$(STAMP): requirements.lock pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	# torch first and pinned: the CPU wheel (an unpinned torch pulls a CUDA build)
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -r requirements.lock
	$(BIN)/pip install -q --no-deps -e .
	@touch $(STAMP)

# The optional MuJoCo Warp stepper (pyproject's `warp` extra, pinned as tested): `make test`
# installs it so the Warp-vs-C equality test runs; `make demo` never needs it. warp-lang is a
# ~150 MB wheel; its kernels compile on first use (about 50 s on 2 busy cores), then are cached
# in ~/.cache/warp. Its other dependencies (absl-py, etils) are in requirements.lock.
$(WARP_STAMP): $(STAMP)
	$(BIN)/pip install -q --no-deps mujoco-warp==3.11.0 warp-lang==1.20.1
	@touch $(WARP_STAMP)

warp: $(WARP_STAMP)

demo: $(STAMP) render
	$(BIN)/tactopt demo

# The report test renders the HTML page in a real headless browser: Debian's Chromium.
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  echo "installing Debian's chromium for the report's browser test"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium >/dev/null; }

# The report's hand images and rollouts are rendered offscreen by MuJoCo through Mesa's EGL
# (a machine without it gets a report that says so; `make test` then skips those checks).
render:
	@ldconfig -p 2>/dev/null | grep -q libEGL_mesa || { \
	  echo "installing Mesa's EGL for the report's rendered hand and rollouts"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null \
	  || echo "warning: Mesa's EGL not installed; the report will say it cannot render the hand"; }

test: $(STAMP) $(WARP_STAMP) browser render
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

# docs/export.md's column tables, from the schema in src/tactopt/store/export.py;
# docs/results.md, from benchmarks/results/*.json
docs: $(STAMP)
	$(BIN)/python -c "from tactopt.store.export import update_docs; update_docs('docs/export.md')"
	$(BIN)/python benchmarks/render_results.py

clean-venv:
	rm -rf $(VENV)
