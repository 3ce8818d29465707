# Two commands on a fresh machine: `make run` and `make test`.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
RUN_ARGS ?=

.PHONY: run test lint setup system-packages test-system-packages

# libusb-1.0-0: needed by the open3d wheel; graphviz: `dot` for diagrams.
system-packages:
	@scripts/ensure_system_packages.sh libusb-1.0-0 graphviz

# chromium: the browser check of the recorded Meshcat replay.
test-system-packages: system-packages
	@scripts/ensure_system_packages.sh chromium

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null || { echo "missing $(PYTHON): install Python 3.11" >&2; exit 1; }
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	@touch $@

setup: system-packages $(STAMP)

run: setup
	$(BIN)/handover run --record out/handover.html $(RUN_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check handover_drake scripts tests

test: test-system-packages $(STAMP) lint
	$(BIN)/python -m pytest -q -n auto
