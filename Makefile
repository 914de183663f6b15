# sphval: two commands for a new user (README): `make report` and `make test`.
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
SOURCES := $(wildcard csrc/*.c csrc/*.h csrc/*.def csrc/*/*.c csrc/*/*.h) pyproject.toml setup.py sphval/_build.py

.PHONY: all setup report test check regress-portable bench validate lint clean wheel-test \
	example-report

all: test

# create the venv, install sphval (cffi builds csrc/ into sphval/_core) with test extras
$(STAMP): $(SOURCES)
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	rm -f sphval/_core*.so
	$(BIN)/python -m pip install -q -e ".[test]"
	@touch $(STAMP)

setup: $(STAMP)

# run the default study into reports/runs, then render it (the report runs nothing)
report: $(STAMP)
	$(BIN)/sphval study default --out reports/runs
	$(BIN)/sphval report reports/runs --out reports

# the unit tests; the long validations (marker validation) run in make validate
test: $(STAMP)
	$(BIN)/python -m pytest -q -m "not validation"

# issue 16: the C core under AddressSanitizer + UBSan (any report aborts) running the
# driver tests/c/driver.c (2D two-phase, dam break, 3D, bad calls), then the API fuzz
# (tests/test_api_fuzz.py) through a sanitized build of the binding with the ASan runtime
# preloaded (leak detection off there: the interpreter itself does not free everything)
SAN := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
check: $(STAMP)
	@mkdir -p build/check
	gcc -std=c99 -Wall -Wextra -pedantic -Werror -O1 -g -fopenmp $(SAN) -Icsrc \
		$(wildcard csrc/*.c csrc/*/*.c) tests/c/driver.c -lm -o build/check/driver
	build/check/driver
	SANITIZE="$(SAN)" $(BIN)/python tests/c/build_asan_core.py build/check
	LD_PRELOAD=$$(gcc -print-file-name=libasan.so) ASAN_OPTIONS=detect_leaks=0 \
		PYTHONPATH=build/check SPHVAL_FUZZ_CORE=_sv_asan_core SPHVAL_FUZZ_EXAMPLES=200 \
		$(BIN)/python tests/test_api_fuzz.py build/check/fuzz-calls.log

# the settling-curve regression with a portable build of the core (SPHVAL_PORTABLE=1,
# compiled into a temporary folder): the references must hold off this machine's CPU too
regress-portable: $(STAMP)
	$(BIN)/python -m sphval.studies.regress --portable

bench: $(STAMP)
	$(BIN)/python -m pytest benchmarks -q --benchmark-only --benchmark-columns=mean,stddev,rounds \
		--benchmark-json=reports/benchmarks.json -p no:randomly -s

validate: $(STAMP)
	$(BIN)/python -m pytest -q -m validation
	$(BIN)/sphval study default --full --out reports/runs-full
	$(BIN)/sphval report reports/runs-full --out reports

# build the wheel, install it into a fresh venv outside the repository and run the first
# commands of a user there (sphval cases, short runs, sphval regress)
wheel-test:
	.ci/wheel-test $(PY)

# the versioned example report: the reduced default job, rendered with small PNGs
example-report: $(STAMP)
	rm -rf reports/example reports/runs-example
	$(BIN)/sphval study default --reduced --out reports/runs-example
	SPHVAL_REPORT_DPI=72 $(BIN)/sphval report reports/runs-example --out reports/example

lint: $(STAMP)
	$(BIN)/ruff check sphval tests benchmarks
	gcc -std=c99 -Wall -Wextra -pedantic -Werror -fopenmp -O2 -fsyntax-only $(wildcard csrc/*.c csrc/*/*.c)

clean:
	rm -rf build *.egg-info sphval/_core*.so .pytest_cache
