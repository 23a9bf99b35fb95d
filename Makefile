# One way to set up: `make paper` and `make test` create the virtual environment, install
# everything (build requirements, the package with its C++ core, test tools) and run.
VENV ?= .venv
PY := $(VENV)/bin/python
BUILD_REQUIRES = $(shell python3 -c "import tomllib; print(' '.join(repr(r) for r in tomllib.load(open('pyproject.toml','rb'))['build-system']['requires']))")

.PHONY: tools lint format install browser paper test docs sanitize bench clean

$(PY):
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# The build requirements and the build tools (CMake, Ninja), and the linters (ruff, clang-format).
LINTERS = 'ruff>=0.15,<0.18' 'clang-format>=19,<24'
tools: $(PY)
	$(PY) -m pip install --quiet $(BUILD_REQUIRES) ninja cmake $(LINTERS)

# ruff's checks and formatting (pyproject.toml, [tool.ruff]) and clang-format's (.clang-format)
# over the whole tree; `make format` applies both formatters.
CPP_SOURCES := $(wildcard cpp/include/servoarm/*.hpp cpp/src/*.cpp cpp/src/*.hpp cpp/bindings/*.cpp \
                          cpp/bindings/*.hpp cpp/tests/*.cpp examples/cpp/*.cpp bench/*.cpp)
lint: tools
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/clang-format --dry-run --Werror $(CPP_SOURCES)

format: tools
	$(VENV)/bin/ruff format .
	$(VENV)/bin/clang-format -i $(CPP_SOURCES)

# Without build isolation, so that the C++ build (cached in build/) is incremental and the
# build requirements are not downloaded again on every install.
install: tools
	$(PY) -m pip install --quiet --no-build-isolation '.[test,docs]'

paper: install
	$(VENV)/bin/servoarm paper --out out/paper

# The report's test opens it in Debian's headless Chromium (driven by playwright, from PyPI).
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
browser:
	@command -v chromium >/dev/null || { $(SUDO) apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends chromium; }

# The linters first, then the C++ core's tests (cpp/tests) and examples under the sanitizers,
# then the documentation site (tests/test_docs.py opens it), then every Python test.
test: lint install sanitize browser docs
	$(PY) -m pytest

# The documentation site, from docs/ and the installed package's docstrings, into build/docs/html
# (open index.html from disk). Warnings are errors; the tutorials (docs/tutorials) run as it builds.
docs: install
	$(VENV)/bin/sphinx-build -W --keep-going -q -b html docs build/docs/html

# The C++ core's tests and the C++ examples (examples/cpp) under AddressSanitizer (with
# LeakSanitizer) and UndefinedBehaviorSanitizer, in their own incremental build tree: Debug, so that Eigen's and our assertions are on, but at
# -O1 with line tables only (-g1), which compiles the Pinocchio unit as fast as -O0 -g and runs
# the tests about six times faster. GCC's runtimes (libasan, libubsan) come with g++ (libgcc-12-dev
# depends on them). Any report fails the run: UBSan is compiled not to recover, ASan stops at its
# first error, and LeakSanitizer fails the run on a leak at exit.
SANITIZE_DIR := build/sanitize
ASAN_OPTIONS := halt_on_error=1:detect_leaks=1:detect_stack_use_after_return=1:check_initialization_order=1:strict_init_order=1:strict_string_checks=1
UBSAN_OPTIONS := halt_on_error=1:print_stacktrace=1
sanitize: tools
	$(VENV)/bin/cmake -Wno-dev -S . -B $(SANITIZE_DIR) -G Ninja -DCMAKE_MAKE_PROGRAM=$(abspath $(VENV))/bin/ninja \
	  -DPython_EXECUTABLE=$(abspath $(PY)) -DCMAKE_BUILD_TYPE=Debug '-DCMAKE_CXX_FLAGS_DEBUG=-O1 -g1' \
	  -DSERVOARM_BUILD_TESTS=ON -DSERVOARM_SANITIZE=ON
	$(VENV)/bin/cmake --build $(SANITIZE_DIR) --target test_core test_chain_dynamics example_closed_loop
	ASAN_OPTIONS=$(ASAN_OPTIONS) UBSAN_OPTIONS=$(UBSAN_OPTIONS) $(VENV)/bin/ctest --test-dir $(SANITIZE_DIR) --output-on-failure

bench: install
	$(PY) bench/run.py

clean:
	rm -rf build $(VENV)
