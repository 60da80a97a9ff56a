# The README's two commands:
#   make run    install what is missing, build, start xinsd with a demo venue (var/)
#   make test   install what is missing, build, run the whole suite with ctest
MAKEFLAGS += --no-print-directory
BUILD_DIR ?= build
JOBS ?= 2
BUILD_TYPE ?= RelWithDebInfo

.PHONY: all deps configure build test run clean

all: build

deps:
	@scripts/install-deps.sh

configure: deps
	@cmake -S . -B $(BUILD_DIR) -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) >/dev/null

build: configure
	@cmake --build $(BUILD_DIR) -j$(JOBS)

test: build
	@ctest --test-dir $(BUILD_DIR) -j$(JOBS) --output-on-failure

run: build
	@scripts/run-demo.sh

clean:
	rm -rf $(BUILD_DIR)
