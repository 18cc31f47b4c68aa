# The two commands (README.md): `make mission` and `make test`. Both install
# missing system packages, configure and build Release into build/.
BUILD_DIR ?= build
JOBS ?= $(shell nproc)
# `make fuzz`: seconds per fuzz target (docs/reliability.md, "Fuzzing").
FUZZ_SECONDS ?= 60
# `make test` ends with this many seconds per fuzz target when clang and
# libFuzzer are installed (0: skip), from the committed seeds with a fixed
# random seed; the first run builds build-fuzz/.
TEST_FUZZ_SECONDS ?= 3

.PHONY: all deps configure build test test-asan test-tsan mission fuzz clean

all: build

deps:
	@bash scripts/install_deps.sh

configure: deps
	@if [ ! -f $(BUILD_DIR)/CMakeCache.txt ]; then \
	  gen=$$(command -v ninja >/dev/null 2>&1 && echo Ninja || echo "Unix Makefiles"); \
	  cmake -S . -B $(BUILD_DIR) -G "$$gen" -DCMAKE_BUILD_TYPE=Release; \
	fi

build: configure
	cmake --build $(BUILD_DIR) -j $(JOBS)

test: build
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS)
	@if [ "$(TEST_FUZZ_SECONDS)" != 0 ]; then \
	  bash scripts/fuzz.sh --if-available --fresh-corpus --seed=1 --seconds=$(TEST_FUZZ_SECONDS) \
	    --jobs=$(JOBS) --summary=build-fuzz/fuzz_test_summary.md; fi

# Installs clang and libFuzzer if missing, builds build-fuzz/ and runs every
# fuzz target for FUZZ_SECONDS (summary in build-fuzz/fuzz_summary.md).
fuzz:
	@bash scripts/install_deps.sh --fuzz
	bash scripts/fuzz.sh --seconds=$(FUZZ_SECONDS) --jobs=$(JOBS)

# The whole tree with AddressSanitizer + UndefinedBehaviorSanitizer
# (build-asan/) or ThreadSanitizer (build-tsan/), then every test there
# (scripts/sanitize.sh; docs/reliability.md, "Sanitizers").
test-asan:
	bash scripts/sanitize.sh asan --jobs=$(JOBS)

test-tsan:
	bash scripts/sanitize.sh tsan --jobs=$(JOBS)

mission: build
	@bash scripts/mission.sh $(BUILD_DIR)

clean:
	rm -rf $(BUILD_DIR)
