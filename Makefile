# The README's commands. Every target works on a fresh Debian 12/13 machine as root
# and can be run again: each step only does what is not done yet.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
APT_PACKAGES := build-essential cmake ninja-build pkg-config python3 python3-dev python3-venv \
	liboctomap-dev octomap-tools libpcl-dev libeigen3-dev libgtest-dev
BUILD_DIR := build/py
JOBS ?= $(shell nproc)

.PHONY: install apt venv test ctest pytest demo bench clean

install: apt venv
	CMAKE_BUILD_PARALLEL_LEVEL=$(JOBS) $(PIP) install --no-build-isolation -q '.[test]'

apt:
	@missing=$$(for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then \
		echo "apt-get install $$missing"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	fi

venv:
	@[ -x $(PY) ] || python3 -m venv $(VENV)
	@$(PIP) install -q --upgrade pip >/dev/null
	@$(PIP) install -q "scikit-build-core>=0.10" "pybind11>=2.12" cmake ninja

test: install ctest pytest

ctest:
	ctest --test-dir $(BUILD_DIR) --output-on-failure -j $(JOBS)

pytest:
	$(PY) -m pytest -q tests/python

demo: install
	$(VENV)/bin/ess demo

bench: install
	$(PY) benchmarks/bench_raycast.py --json build/bench_raycast.json
	$(PY) benchmarks/bench_pk.py --json build/bench_pk.json
	$(PY) benchmarks/bench_nbs.py --json build/bench_nbs.json

clean:
	rm -rf build $(VENV) demo
