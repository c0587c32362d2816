# luxel: set-up, demo and tests. `make demo` and `make test` do all the set-up on a fresh machine.
PY      ?= python3
VENV    := .venv
VPY     := $(VENV)/bin/python
STAMP   := $(VENV)/.installed

.PHONY: install demo test bench clean golden

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(VPY) -m pip install -q --upgrade pip
	$(VPY) -m pip install -q -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/luxel demo -o demo-output

test: $(STAMP)
	$(VPY) -m pytest -q

bench: $(STAMP)
	$(VPY) bench/bench_accel.py
	$(VPY) bench/bench_render.py

# Regenerate the golden images under tests/golden/ (review the diff before committing).
golden: $(STAMP)
	$(VPY) -m tests.make_golden

clean:
	rm -rf $(VENV) demo-output .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
