# poolbot: `make run` starts the main job, `make test` runs every test. Both build .venv themselves.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint bench deps-node deps-browser

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/poolbot serve

# Node.js MicroPython (firmware checks on real MicroPython), when the firmware ships its package.json.
deps-node:
	@if [ -f firmware/mpy/package.json ] && [ ! -d firmware/mpy/node_modules ]; then \
		cd firmware/mpy && npm install --no-audit --no-fund --silent; fi

# Debian's chromium for the browser tests (root on CI and developer machines).
deps-browser:
	@command -v chromium >/dev/null 2>&1 || { \
		if [ "$$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq chromium >/dev/null; \
		else echo "chromium missing: sudo apt-get install chromium"; fi; }

test: $(STAMP) deps-node deps-browser
	$(BIN)/ruff check .
	$(BIN)/pytest

lint: $(STAMP)
	$(BIN)/ruff check .
