# The README's two commands:
#   make run    install what is missing, build, start xinsd with a demo venue (var/)
#   make test   install what is missing, build, run the whole suite with ctest
#   (make test-sanitize: the same suite under ASan + UBSan, in build-sanitize/)
MAKEFLAGS += --no-print-directory
BUILD_DIR ?= build
JOBS ?= 2
BUILD_TYPE ?= RelWithDebInfo

.PHONY: all deps configure build test test-sanitize run clean

all: build

deps:
	@scripts/install-deps.sh

configure: deps
	@cmake -S . -B $(BUILD_DIR) -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) >/dev/null

build: configure
	@cmake --build $(BUILD_DIR) -j$(JOBS)

test: build
	@ctest --test-dir $(BUILD_DIR) -j$(JOBS) --output-on-failure

# The whole suite again, built with AddressSanitizer and UndefinedBehaviorSanitizer (issue 7),
# in its own build tree. Not run by CI yet: the tests that run a server fail under it (README).
SANITIZE_DIR ?= build-sanitize
test-sanitize: deps
	@cmake -S . -B $(SANITIZE_DIR) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DXINS_SANITIZE=address,undefined \
	  -DXINS_BUILD_BENCHMARKS=OFF >/dev/null
	@cmake --build $(SANITIZE_DIR) -j$(JOBS)
	@ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
	  ctest --test-dir $(SANITIZE_DIR) -j$(JOBS) --output-on-failure

run: build
	@scripts/run-demo.sh

clean:
	rm -rf $(BUILD_DIR) $(SANITIZE_DIR)
