# The two entry points of the README. Each does its own set-up on a fresh machine.
PY      ?= python3.11
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
CPARTNR := $(BIN)/cpartnr
# llama-cpp-python builds from source; use both cores.
export CMAKE_BUILD_PARALLEL_LEVEL ?= 2

.PHONY: run test install lint typecheck pytest browser clean

run: install
	$(CPARTNR) tasks verify tasks/val
	$(CPARTNR) ablate --agents scripted --split val --out runs/ablation --resume

test: install browser lint typecheck pytest

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# Debian's Chromium for the HTML report test (a test tool's own browser download cannot work here).
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	  else echo "chromium missing: the browser test will be skipped (install Debian's chromium)"; fi; }

lint: install
	$(BIN)/ruff check cpartnr tests
	$(BIN)/ruff format --check cpartnr tests

typecheck: install
	$(BIN)/mypy

pytest: install
	$(BIN)/pytest -q

clean:
	rm -rf $(VENV) .mypy_cache .pytest_cache .ruff_cache
