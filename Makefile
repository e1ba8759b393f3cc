# Two entry points on a fresh machine: `make demo` and `make test`.
# Both install the versions locked in uv.lock (every direct and transitive dependency of
# .[all,test] and of the native build) into .venv with uv, itself pinned here.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
UV_VERSION := 0.13.15
UV := .uv/bin/uv
export UV_PYTHON_DOWNLOADS := never
# the native core is compiled by the editable install: rebuild when it changes
NATIVE := CMakeLists.txt $(wildcard native/src/*.cpp native/python/*.cpp native/include/sensorless/*.hpp native/cmake/*)
EXTRAS := --extra all --extra test
# one worker per core (pytest-xdist); modules whose fixtures are expensive runs stay on one
# worker (xdist_group); `make test PYTEST_WORKERS=0` runs in one process
PYTEST_WORKERS ?= auto

.PHONY: demo test check lint lock test-latest bench clean browser study-demo

$(UV):
	$(PYTHON) -m venv .uv
	.uv/bin/python -m pip install --quiet --disable-pip-version-check uv==$(UV_VERSION)

# Bytecode is compiled at install (--compile-bytecode, and compileall for the editable src/):
# where PYTHONDONTWRITEBYTECODE is set, as on CI, every process would otherwise compile
# numpy, scipy, MuJoCo and the rest from source again (4.3 s of imports instead of 1.2 s,
# for each of the suite's hundreds of command-line runs).
# The build group (scikit-build-core, nanobind, numpy, pin, cmeel-*, cmake, ninja) goes into the
# venv first and the build uses it (no isolation, [tool.uv] in pyproject.toml): the extension
# is then compiled against the very Pinocchio the venv runs.
$(STAMP): $(UV) pyproject.toml uv.lock $(NATIVE)
	@$(UV) lock --check --quiet --python $(PYTHON) || { \
	  echo "uv.lock does not match pyproject.toml (a dependency edited without relocking?): run 'make lock'" >&2; \
	  exit 1; }
	$(UV) sync --quiet --locked --python $(PYTHON) --only-group build
	$(UV) sync --quiet --locked --python $(PYTHON) $(EXTRAS) --group build --reinstall-package sensorless --compile-bytecode
	$(VENV)/bin/python -m compileall -q src
	touch $(STAMP)

# Refresh uv.lock to the newest releases that pyproject.toml allows; then `make test`.
lock: $(UV)
	$(UV) lock --upgrade --python $(PYTHON)

# The newest releases, unlocked, in a venv of their own: finds an upstream break before a user
# does. Runs the same checks as `make test`.
LATEST := .venv-latest
test-latest: $(UV) browser
	$(UV) venv --quiet --allow-existing --python $(PYTHON) $(LATEST)
	$(UV) pip install --quiet --python $(LATEST)/bin/python --upgrade --group build
	$(UV) pip install --quiet --python $(LATEST)/bin/python --upgrade --reinstall-package sensorless \
	  --no-build-isolation -C build-dir=build/latest -e '.[all,test]'
	$(UV) pip freeze --quiet --python $(LATEST)/bin/python > $(LATEST)/versions.txt
	touch $(LATEST)/.installed
	$(MAKE) check VENV=$(LATEST)

demo: $(STAMP)
	$(VENV)/bin/sensorless run scenarios/paper_2r.toml --out out/paper_2r

# Debian's Chromium: the study report is opened headless by a test (tests/report/test_study_report.py)
browser:
	@command -v chromium > /dev/null || command -v chromium-browser > /dev/null || { \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium > /dev/null; }

test: $(STAMP) browser
	$(MAKE) check

check:
	$(VENV)/bin/ruff check src tests benchmarks scenarios studies
	$(VENV)/bin/ruff format --check src tests benchmarks scenarios studies
	$(VENV)/bin/mypy
	$(VENV)/bin/lint-imports --no-cache
	SENSORLESS_REQUIRE_BROWSER=1 $(PY) -m pytest -n $(PYTEST_WORKERS) --dist loadgroup

# out/bench.json: the native core's figures with their baselines (bench_native.py); then what
# bounds the closed loops and the live monitor, part by part
bench: $(STAMP)
	$(PY) benchmarks/bench_native.py
	$(PY) benchmarks/bench_paper_2r.py
	$(PY) benchmarks/bench_mujoco_panda.py
	$(PY) benchmarks/bench_monitor_ur10e.py
	$(PY) benchmarks/bench_identify.py

# 1,000 randomized Panda hits (studies/panda/robustness.toml) with their report, then the paper
# 2R ROC study (studies/paper_2r/roc.toml): out/study_panda/report.html, out/study_paper_2r/
study-demo: $(STAMP)
	$(VENV)/bin/sensorless study studies/panda/robustness.toml --out out/study_panda
	$(VENV)/bin/sensorless study studies/paper_2r/roc.toml --out out/study_paper_2r

clean:
	rm -rf $(VENV) $(LATEST) .uv out build
