# Two commands: `make test` and `make demo`. Both create .venv when it is missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: test demo bench seeds load fuzz lint venv clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

test: lint
	$(PY) -m pytest -q

# the suite exits 1 when a run fails (the dvsf2 baseline usually does): the results are still the demo's output;
# 2 (a bad scenario file) or anything else is an error. On virtual time (real TCP, a clock that jumps when
# everyone waits): the same table on every machine, about 36 s of computation (bench/virtual_clock.py).
demo: $(STAMP)
	$(PY) -m controller suite scenarios --out results --planner dcf2 dvsf2 --virtual-time || test $$? -eq 1

bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	$(PY) bench/codec.py
	$(PY) bench/client.py
	$(PY) bench/emulator.py
	$(PY) bench/planner.py
	$(PY) bench/virtual_clock.py

# every paper scenario with seeds 0-39 on virtual time, two at a time: results/seeds/runs.csv and summary.md
seeds: $(STAMP)
	$(PY) -m controller sweep scenarios --seeds 0-39 --jobs 2 --out results/seeds

# 64 robots, 64 clients commanding every 40 ms, for 60 s (issue 7)
load: $(STAMP)
	$(PY) bench/load.py --seconds 60

# coverage-guided fuzzing of the framer, the command decoder and the robot session (atheris)
fuzz: $(STAMP)
	$(PY) -m pip install --quiet atheris
	$(PY) bench/fuzz_atheris.py --seconds 60

clean:
	rm -rf $(VENV) results .pytest_cache .mypy_cache .ruff_cache
