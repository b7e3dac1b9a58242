# trajbench: `make run` (quick benchmark + report) and `make test` set up .venv themselves.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
EXTRAS ?= peers,dask,dev,qpbench

.PHONY: setup run test nightly clean

setup: $(STAMP)

# Re-created only when missing or older than pyproject.toml (idempotent).
$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[$(EXTRAS)]'
	@touch $(STAMP)

run: $(STAMP)
	$(BIN)/trajbench run --suite quick --out results
	$(BIN)/trajbench report $$(cat results/LATEST)

test: $(STAMP)
	$(BIN)/python -m pytest tests

nightly: $(STAMP)
	$(BIN)/trajbench nightly --out results

clean:
	rm -rf $(VENV) build *.egg-info
