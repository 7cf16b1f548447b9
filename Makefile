# The README's two commands: `make demo` and `make test`. Both bootstrap .venv if missing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint docs clean-venv browser render

$(STAMP): requirements.lock pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	# torch first and pinned: the CPU wheel (an unpinned torch pulls a CUDA build)
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -r requirements.lock
	$(BIN)/pip install -q --no-deps -e .
	@touch $(STAMP)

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

test: $(STAMP) browser render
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
