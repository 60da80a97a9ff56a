# The README's two commands:
#   make run    install what is missing, build, start xinsd with a demo venue (var/)
#   make test   install what is missing, build, run the whole suite with ctest
#   (make fleet: scripts/fleet.sh up 3 var/fleet)
#   (make test-sanitize: the same suite under ASan + UBSan, in build-asan/; make test-tsan;
#    make fuzz)
MAKEFLAGS += --no-print-directory
space := $(subst ,, )
BUILD_DIR ?= build
JOBS ?= 2
BUILD_TYPE ?= RelWithDebInfo

.PHONY: all deps configure build test sanitize-build test-sanitize test-tsan fuzz run fleet clean

all: build

deps:
	@scripts/install-deps.sh

configure: deps
	@cmake -S . -B $(BUILD_DIR) -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) >/dev/null

build: configure
	@cmake --build $(BUILD_DIR) -j$(JOBS)

test: build
	@ctest --test-dir $(BUILD_DIR) -j$(JOBS) --output-on-failure

# The whole suite again, built by clang with AddressSanitizer and UndefinedBehaviorSanitizer
# (issue 7), in its own build tree, with the fuzz targets as libFuzzer binaries (tests/fuzz);
# then `make fuzz` runs each target for FUZZ_SECONDS from its seed corpus. CI runs both.
# (gcc 12's -fsanitize builds miscompile the worker-pool lambdas: docs/testing.md, Sanitizers and fuzzing.)
SANITIZE_DIR ?= build-asan
FUZZ_SECONDS ?= 30
SANITIZE_ENV = ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1
# The sanitizer builds' configure step: clang, -O1 with line tables, no benchmarks.
CLANG_CONFIGURE = CC=clang CXX=clang++ cmake -S . -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" -DXINS_BUILD_BENCHMARKS=OFF
sanitize-build: deps
	@$(CLANG_CONFIGURE) -B $(SANITIZE_DIR) -DXINS_SANITIZE=address,undefined -DXINS_FUZZ=ON \
	  >/dev/null
	@cmake --build $(SANITIZE_DIR) -j$(JOBS)

# FleetIntegration's 60 s real-time spread adds nothing under the sanitizers that
# FleetResilience (the same map copy, checkpoints, restores, drains) does not exercise.
test-sanitize: sanitize-build
	@$(SANITIZE_ENV) ctest --test-dir $(SANITIZE_DIR) -j$(JOBS) --output-on-failure \
	  -E '^FleetIntegration$$'

# ThreadSanitizer on xins' own concurrency: the map store and its snapshot cache under
# concurrent readers and writers, the session registry, and the session queue. Not the tests that go through gRPC
# or pass absl::Status between threads (http_sessions_test): Debian's libgrpc and libabsl are
# not instrumented, so TSan reports their handoffs as races (docs/testing.md, Sanitizers and fuzzing).
TSAN_DIR ?= build-tsan
TSAN_TARGETS = store_test store_maps_test session_registry_test session_queue_test
test-tsan: deps
	@$(CLANG_CONFIGURE) -B $(TSAN_DIR) -DXINS_SANITIZE=thread >/dev/null
	@cmake --build $(TSAN_DIR) -j$(JOBS) --target $(TSAN_TARGETS)
	@TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1" \
	  ctest --test-dir $(TSAN_DIR) -j$(JOBS) --output-on-failure \
	  -R '^($(subst $(space),|,$(TSAN_TARGETS)))$$'

fuzz: sanitize-build
	@$(SANITIZE_ENV) scripts/fuzz.sh $(SANITIZE_DIR) $(FUZZ_SECONDS)

run: build
	@scripts/run-demo.sh

# A fleet on loopback (scripts/fleet.sh): Redis, the admin, FLEET_REPLICAS replicas, HAProxy,
# state in FLEET_DIR; prints a JSON line per part. Stop it: scripts/fleet.sh down var/fleet
FLEET_REPLICAS ?= 3
FLEET_DIR ?= var/fleet
fleet: build
	@scripts/fleet.sh up $(FLEET_REPLICAS) $(FLEET_DIR)

clean:
	rm -rf $(BUILD_DIR) $(SANITIZE_DIR) $(TSAN_DIR)
