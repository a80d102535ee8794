# humomo: the two set-up commands of the README, and a few helpers.
#   make demo   install (virtualenv + release build) and run the main job
#   make test   install with test extras and run every test, Rust and Python
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
PIP     = $(PY) -m pip

.PHONY: demo test test-rs test-py install install-test bench bench-peers clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip

# pip builds the Rust extension in release mode through maturin (PEP 517/660).
install: $(PY)
	$(PIP) install --quiet -e .

install-test: $(PY)
	$(PIP) install --quiet -e '.[test]'

demo: install
	$(PY) -m humomo demo

test: install-test test-rs test-py

# The core and CLI crates need no Python; the bindings crate is tested through pytest.
# tests/conftest.py (CARGO_TEST_RS) builds the CLI binary with these same arguments. The
# second line runs each criterion bench once in test mode, on the debug build just made (the
# same packages, so the same features: only criterion and the two benches compile).
test-rs:
	cargo test --workspace --exclude humomo-py
	cargo test --workspace --exclude humomo-py --bench '*'

# Two pytest-xdist workers, a test file each at a time (module fixtures are built once):
# the README's clean-virtualenv test runs beside the rest (tests/conftest.py, SLOW_FIRST).
PYTEST_WORKERS ?= 2
test-py: $(PY)
	$(PY) -m pytest tests -q -n $(PYTEST_WORKERS) --dist loadfile

bench:
	cargo bench --bench dtw

bench-peers: $(PY)
	$(PIP) install --quiet -e '.[bench]'
	$(PY) benches/compare_peers.py --markdown

clean:
	cargo clean
	rm -rf $(VENV)
