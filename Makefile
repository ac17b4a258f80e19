# One-command set-up: `make test` and `make demo` work on a fresh Debian machine.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
PROFILE ?= demo

.PHONY: setup test lint demo bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml .ci/setup-system
	bash .ci/setup-system
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# The CPU build of torch: a local wheel where one exists, else PyTorch's CPU index.
	$(BIN)/pip install -q torch==2.13.0 || $(BIN)/pip install -q torch --index-url https://download.pytorch.org/whl/cpu
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check adfa baselines vpr_night tests benchmarks

# two worker processes, each test file on one of them (its module fixtures built once): ~9.5 min instead of ~13
# on the 2-core host; every test stays order-independent (tests/conftest.py), so this changes no result
test: lint
	$(BIN)/python -m pytest -n 2 --dist loadfile

demo: $(STAMP)
	$(BIN)/vpr-night demo --profile $(PROFILE)

bench: $(STAMP)
	$(BIN)/python -m benchmarks

clean:
	rm -rf $(VENV) runs
