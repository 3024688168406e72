# cartpend: `make demo` runs the main job, `make test` runs every test.
# Both set up what they need on a fresh machine: the Rust workspace, and a
# Python virtualenv in .venv with the `cartpend` package (py-bindings/, built
# by maturin) and its dependencies from PyPI: the demo only the core and the
# [bench] extra (no torch: the shipped policies run from their exported files),
# the tests every extra. Stamp files in .venv keep a second run fast; delete
# .venv to start over.

CARGO ?= cargo
PYTHON ?= python3
VENV := $(abspath .venv)
VPY := $(VENV)/bin/python
VENV_ENV := VIRTUAL_ENV=$(VENV) PATH=$(VENV)/bin:$$PATH

# What the extension is built from: when any of it changes, it is rebuilt.
EXT_SOURCES := $(shell find py-bindings/src env-core/src env-core/profiles baselines/src rig/src sysid/src -type f 2>/dev/null) \
	py-bindings/Cargo.toml py-bindings/pyproject.toml env-core/Cargo.toml baselines/Cargo.toml rig/Cargo.toml sysid/Cargo.toml

.PHONY: demo test test-realtime wheel wheel-check build bench bench-py bench-all py clean

build:
	$(CARGO) build --release --workspace

# The virtualenv with maturin (and pip's cache for everything else).
$(VENV)/.stamp-venv:
	$(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip
	$(VPY) -m pip install --quiet "maturin>=1.5,<2"
	touch $@

# The extension, installed editable with its dependencies and test extras
# (numpy, gymnasium, stable-baselines3, pytest: see py-bindings/pyproject.toml).
# It installs the demo's too.
# (An extension built before the abi3 one, `_core.cpython-*.so`, would shadow it: it goes.)
STALE_EXT := py-bindings/python/cartpend/_core.cpython-*.so
$(VENV)/.stamp-cartpend: $(VENV)/.stamp-venv $(EXT_SOURCES)
	rm -f $(STALE_EXT)
	cd py-bindings && $(VENV_ENV) maturin develop --release --extras test
	touch $@ $(VENV)/.stamp-demo

# The demo's: the core and the [bench] extra (matplotlib), no torch.
$(VENV)/.stamp-demo: $(VENV)/.stamp-venv $(EXT_SOURCES)
	rm -f $(STALE_EXT)
	cd py-bindings && $(VENV_ENV) maturin develop --release --extras bench
	touch $@

# The Rust tools (`cartpend-rig`, `cartpend-sysid`) come with the extension: console
# scripts of the package that run each tool's `main` inside it (cartpend._tools).
py: $(VENV)/.stamp-cartpend

# The main job: the report's LQR from 0.2 rad on both shipped profiles, then
# the default benchmark (LQR variants and the shipped PPO policies, run from
# their exported files, x both drives x every ablation x 3 seeds).
demo: $(VENV)/.stamp-demo
	$(CARGO) run --release -q -p baselines --bin cartpend-sim-demo
	$(VENV)/bin/cartpend bench --pretrained --out out/demo

# Every test: the Rust workspace, the Python suite, and the wheel installed alone
# into a fresh virtualenv without torch, every command run from there (wheel-check).
test: py
	$(CARGO) test --release --workspace
	$(VPY) -m pytest tests/ -q
	$(MAKE) wheel-check

# The wheel (`maturin build --release`: abi3, CPython 3.10 and later, the
# extension with the Rust tools inside) in target/wheels/.
wheel: $(VENV)/.stamp-venv
	rm -f target/wheels/cartpend-*.whl
	cd py-bindings && $(VENV_ENV) maturin build --release --quiet
	@ls -l target/wheels/cartpend-*.whl

# The wheel installed alone into a fresh virtualenv (no torch, no extra), and
# every command run from there (tests/wheel/smoke.py).
WHEEL_VENV := $(abspath .venv-wheel)
wheel-check: wheel
	rm -rf $(WHEEL_VENV)
	$(PYTHON) -m venv $(WHEEL_VENV)
	$(WHEEL_VENV)/bin/python -m pip install --quiet target/wheels/cartpend-*.whl
	$(WHEEL_VENV)/bin/python tests/wheel/smoke.py

# Tests that run on the real clock and real processes (signals, kill -9,
# wall-clock kills): they can fail on a machine busy enough to stall for
# seconds, so CI (`make test`) does not run them.
# They run on the binary, then on the console script the wheel carries (the tool
# inside the extension: it must keep the same safety).
test-realtime: py
	$(CARGO) test --release -p rig --test cli -- --ignored --test-threads 1
	CARTPEND_RIG=$(VENV)/bin/cartpend-rig $(CARGO) test --release -p rig --test cli -- --ignored --test-threads 1

bench:
	$(CARGO) bench -p env-core

# Python-side throughput: ours against gymnasium's CartPole and EnvPool's.
bench-py: py
	$(VPY) -m pip install --quiet "envpool>=0.8" || echo "envpool is not installable here: its figures are skipped"
	$(VPY) benches/python_envs.py

# Every speed figure in one go: the Rust batch (criterion), then the Python
# envs against their peers measured in the same run, as a table and as JSON.
bench-all: py
	$(CARGO) bench -p env-core --bench batch_step
	$(VPY) -m pip install --quiet "envpool>=0.8" || echo "envpool is not installable here: its figures are skipped"
	mkdir -p out
	$(VPY) benches/python_envs.py --json out/bench.json

clean:
	$(CARGO) clean
