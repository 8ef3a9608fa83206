#!/bin/sh
# Builds every target with AddressSanitizer and UndefinedBehaviorSanitizer into build-sanitize/
# (-DSRBF_SANITIZE=ON) and runs the test suite there: any invalid access, leak of our own code or
# undefined behaviour fails the test that hits it. Slower than tools/test.sh (about 3x); not run
# by CI. Mesa's lavapipe is not instrumented, but its allocations are checked for leaks too.
set -eu
cd "$(dirname "$0")/.."
cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSRBF_SANITIZE=ON >/dev/null
cmake --build build-sanitize -j"$(nproc)"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-sanitize --output-on-failure -j1 "$@"
