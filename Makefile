# One way to set up: `make paper` and `make test` create the virtual environment, install
# everything (build requirements, the package with its C++ core, test tools) and run.
VENV ?= .venv
PY := $(VENV)/bin/python
BUILD_REQUIRES = $(shell python3 -c "import tomllib; print(' '.join(repr(r) for r in tomllib.load(open('pyproject.toml','rb'))['build-system']['requires']))")

.PHONY: install paper test bench clean

$(PY):
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# Without build isolation, so that the C++ build (cached in build/) is incremental and the
# build requirements are not downloaded again on every install.
install: $(PY)
	$(PY) -m pip install --quiet $(BUILD_REQUIRES) ninja cmake
	$(PY) -m pip install --quiet --no-build-isolation '.[test]'

paper: install
	$(VENV)/bin/servoarm paper

test: install
	$(PY) -m pytest

bench: install
	$(PY) bench/run.py

clean:
	rm -rf build $(VENV)
