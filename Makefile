# vtpc — the two commands: `make demo` and `make test`.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= runs/demo
LINTED := vtpc protocol world agents tools tests docs/examples

.PHONY: demo test test-slow lint bench freeze clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml constraints.txt
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

# The paper's Fig. 13: one world and two agent processes over Zenoh on loopback.
demo: $(STAMP)
	$(BIN)/vtpc-run fig13_crossing --out $(OUT) --rrd $(OUT)/run.rrd

test: $(STAMP)
	$(BIN)/python -m pytest -m "not slow" -q

test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow -q

lint: $(STAMP)
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)
	@mkdir -p build/typecheck/vtpc
	@find build/typecheck/vtpc -maxdepth 1 -xtype l -delete  # links to files since removed
	@for d in protocol world agents tools; do ln -sfn ../../../$$d build/typecheck/vtpc/$$d; done
	@for f in vtpc/*.py; do ln -sfn ../../../$$f build/typecheck/$$f; done
	@ln -sfn ../../tests build/typecheck/tests
	$(BIN)/mypy

freeze: $(STAMP)
	$(BIN)/python -m pip freeze --exclude-editable > constraints.txt

clean:
	rm -rf $(VENV) runs build *.egg-info
