# Two commands: `make test` and `make demo`. Both create .venv when it is missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: test demo bench seeds readme load fuzz lint venv clean browser figures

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

# the live view's browser test drives Debian's chromium through playwright (no browser download)
browser:
	command -v chromium >/dev/null || (apt-get update && apt-get install -y chromium)

test: lint browser
	$(PY) -m pytest -q

# numpy's ufuncs, glibc's libm and OpenBLAS pick their code by CPU at run time, and the picks round differently
# (bench/determinism.py shows runs that change with each): these settings make each take what every x86-64-v2
# CPU runs (numpy's baseline loops: new and old feature names, unknown ones are ignored; libm without FMA; the
# oldest OpenBLAS kernels), so that a virtual-time run depends on the software, not on the CPU.
PORTABLE := NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL AVX512_SPR AVX AVX2 FMA3 F16C AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL" \
	GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4 OPENBLAS_CORETYPE=Prescott

# the suite exits 1 when a run fails (the dvsf2 baseline usually does): the results are still the demo's output;
# 2 (a bad scenario file) or anything else is an error. On virtual time (real TCP, a clock that jumps when
# everyone waits) and PORTABLE: the same seed gives the same table with the same software (docs/design.md,
# "What is repeatable").
demo: $(STAMP)
	$(PORTABLE) $(PY) -m controller suite scenarios --out results --planner dcf2 dvsf2 --virtual-time || test $$? -eq 1

bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	$(PY) bench/codec.py
	$(PY) bench/client.py
	$(PY) bench/emulator.py
	$(PY) bench/planner.py
	$(PY) bench/virtual_clock.py

# every paper scenario with seeds 0-19 on virtual time, two at a time, with each planner: results/seeds/runs.csv
# (one row per robot per run) and summary.md (rates, intervals, paired differences)
seeds: $(STAMP)
	$(PORTABLE) $(PY) -m controller sweep scenarios --planner dcf2 dvsf2 --seeds 0-19 --jobs 2 --out results/seeds

# README.md's results section (and docs/img/paper-fig5-dcf2.png) from what demo and seeds wrote on this machine
readme: demo seeds
	$(PY) -m controller.experiments.readme --results results --seeds results/seeds --readme README.md

# 64 robots, 64 clients commanding every 40 ms, for 60 s
load: $(STAMP)
	$(PY) bench/load.py --seconds 60

# coverage-guided fuzzing of the framer, the command decoder and the robot session (atheris)
fuzz: $(STAMP)
	$(PY) -m pip install --quiet atheris
	$(PY) bench/fuzz_atheris.py --seconds 60

# the README's figure and animation of paper-fig5 (dcf2, seed 0, virtual time)
figures: $(STAMP)
	$(PORTABLE) $(PY) -m controller run scenarios/paper-fig5.toml --virtual-time --record --out results/readme-fig5 || test $$? -eq 1
	cp results/readme-fig5/trajectory.png docs/img/paper-fig5-dcf2.png
	$(PY) -m controller animate results/readme-fig5 --out docs/img/paper-fig5-dcf2.gif --width 420 --pace 3

clean:
	rm -rf $(VENV) results .pytest_cache .mypy_cache .ruff_cache
