# Two entry points on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# the native core is compiled by the editable install: rebuild when it changes
NATIVE := CMakeLists.txt $(wildcard native/src/*.cpp native/python/*.cpp native/include/sensorless/*.hpp native/cmake/*)
BUILD_REQUIRES = $(PY) -c "import tomllib; print(' '.join(repr(r) for r in tomllib.load(open('pyproject.toml', 'rb'))['build-system']['requires']))"

.PHONY: demo test lint bench clean browser study-demo

# Build requirements go into the venv first and the build uses them (no isolation): the
# extension is then compiled against the very Pinocchio the venv runs.
$(STAMP): pyproject.toml $(NATIVE)
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	eval $(PY) -m pip install --quiet $$($(BUILD_REQUIRES))
	command -v cmake > /dev/null || $(PY) -m pip install --quiet 'cmake>=3.18' ninja
	$(PY) -m pip install --quiet --no-build-isolation -e '.[all,test]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/sensorless run scenarios/paper_2r.toml --out out/paper_2r

# Debian's Chromium: the study report is opened headless by a test (tests/report/test_study_report.py)
browser:
	@command -v chromium > /dev/null || command -v chromium-browser > /dev/null || { \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium > /dev/null; }

test: $(STAMP) browser
	$(VENV)/bin/ruff check src tests benchmarks scenarios studies
	$(VENV)/bin/ruff format --check src tests benchmarks scenarios studies
	$(VENV)/bin/mypy
	SENSORLESS_REQUIRE_BROWSER=1 $(PY) -m pytest

# out/bench.json: the native core's figures with their baselines (bench_native.py); then what
# bounds the closed loops and the live monitor, part by part
bench: $(STAMP)
	$(PY) benchmarks/bench_native.py
	$(PY) benchmarks/bench_paper_2r.py
	$(PY) benchmarks/bench_mujoco_panda.py
	$(PY) benchmarks/bench_monitor_ur10e.py

# 1,000 randomized Panda hits (studies/panda/robustness.toml) with their report, then the paper
# 2R ROC study (studies/paper_2r/roc.toml): out/study_panda/report.html, out/study_paper_2r/
study-demo: $(STAMP)
	$(VENV)/bin/sensorless study studies/panda/robustness.toml --out out/study_panda
	$(VENV)/bin/sensorless study studies/paper_2r/roc.toml --out out/study_paper_2r

clean:
	rm -rf $(VENV) out
