# cartpend: `make demo` runs the main job, `make test` runs every test.
# Both set up what they need on a fresh machine.

CARGO ?= cargo

.PHONY: demo test build bench clean

build:
	$(CARGO) build --release --workspace

demo: build
	$(CARGO) run --release -q -p baselines --bin cartpend-sim-demo

test:
	$(CARGO) test --release --workspace

bench:
	$(CARGO) bench -p env-core

clean:
	$(CARGO) clean
