#!/usr/bin/env bash
# One entry point for a fresh Debian 12 machine: installs what is missing (apt), configures,
# builds, then runs what was asked.
#   tools/setup.sh demo       build, then solve the built-in scenario with every backend
#   tools/setup.sh test       build, then run every test (CTest)
#   tools/setup.sh sanitize   build with ASan+UBSan in build-asan/, then run every test; then tsan
#   tools/setup.sh tsan       build the concurrency tests with TSan in build-tsan/ and run them
#   tools/setup.sh bench      build, then run the benchmarks
#   tools/setup.sh build      build only
#   tools/setup.sh train ARGS build the SPose trainer (libtorch) in build-train/, then train:
#                             ARGS go to neuropose_train_spose (--out DIR, --epochs N, ...)
#   tools/setup.sh fuzz       build the fuzzers (event readers, the API) with clang in
#                             build-fuzz/, then fuzz each for $NEUROPOSE_FUZZ_SECONDS (default
#                             60) seconds; $NEUROPOSE_FUZZERS picks some (e.g. api_fuzzer)
set -euo pipefail
cd "$(dirname "$0")/.."

readonly PACKAGES=(
  build-essential cmake ninja-build pkg-config clang-format
  libeigen3-dev libopencv-dev libabsl-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libgrpc++-dev protobuf-compiler-grpc protobuf-compiler libprotobuf-dev grpc-proto
  prometheus-cpp-dev prometheus openssl curl
  nginx jq file debootstrap umoci
  liblz4-dev libzstd-dev libflatbuffers-dev flatbuffers-compiler libopengv-dev
  python3-venv python3-pip python3-setuptools python3-grpcio python3-protobuf python3-numpy
  python3-pytest
)
# Tools that may already be on the machine from elsewhere (a vendor's kubectl, NodeSource's
# Node.js): Debian's package only when the command is missing, since the two conflict.
readonly COMMAND_PACKAGES=(
  kubectl:kubernetes-client node:nodejs npm:npm systemd-analyze:systemd
)

# Installs (apt) those of the given packages that are not installed, plus any given as
# extra arguments after "--" unconditionally (already resolved as missing).
apt_install_missing() {
  local missing=() package
  while [ $# -gt 0 ] && [ "$1" != "--" ]; do
    dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed" ||
      missing+=("$1")
    shift
  done
  [ $# -gt 0 ] && shift
  missing+=("$@")
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "setup: installing ${missing[*]}" >&2
  local sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

install_missing_packages() {
  local by_command=() entry
  for entry in "${COMMAND_PACKAGES[@]}"; do
    command -v "${entry%%:*}" >/dev/null || by_command+=("${entry#*:}")
  done
  apt_install_missing "${PACKAGES[@]}" -- "${by_command[@]}"
}

# Two cores and 24 GiB is the reference machine; more jobs only thrash there.
readonly JOBS="${NEUROPOSE_JOBS:-$(nproc)}"

build() {  # build DIR [extra cmake args...]
  local dir="$1"
  shift
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DNEUROPOSE_WERROR=ON "$@" >/dev/null
  cmake --build "$dir" -j "$JOBS"
}

# Starts neuroposed on its embedded defaults (loopback, free ports), streams the built-in
# scene's frames to it on every NeuroPnP backend, and stops it with SIGTERM.
run_service_demo() {
  # Globals, not locals: the EXIT trap runs after this function has returned.
  demo_out="$(mktemp -d)"
  local out="$demo_out"
  ./build/server/neuroposed --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0 \
    >"$out/daemon.out" 2>"$out/daemon.err" &
  demo_daemon_pid=$!
  trap 'kill "$demo_daemon_pid" 2>/dev/null || true; rm -rf "$demo_out"' EXIT
  local daemon_pid="$demo_daemon_pid"
  echo
  echo "== Events to poses: the built-in scene simulated (1 s), then SPose + NeuroPnP =="
  ./build/cli/neuropose simulate --out "$out/builtin.raw" --truth "$out/truth.jsonl" \
    --stride 10
  ./build/cli/neuropose pose --events "$out/builtin.raw" --truth "$out/truth.jsonl" \
    --model builtin --stride 10 >"$out/poses.jsonl"
  echo "first pose line:"
  head -1 "$out/poses.jsonl" | cut -c1-400
  for _ in $(seq 100); do grep -q "metrics on" "$out/daemon.out" && break; sleep 0.1; done
  local address
  address="$(sed -n 's/^neuroposed: serving on //p' "$out/daemon.out")"
  [ -n "$address" ] || { cat "$out/daemon.err" >&2; exit 1; }
  echo
  echo "== The service: neuroposed on $address =="
  cat "$out/daemon.out"
  ./build/cli/neuropose backends --server "$address"
  echo
  echo "== neuropose stream --server $address --demo-frames 24 --backend any =="
  ./build/cli/neuropose stream --server "$address" --demo-frames 24 --backend any \
    >"$out/stream.jsonl"
  echo "first result line:"
  head -1 "$out/stream.jsonl" | cut -c1-400
  echo
  echo "== neuropose stream --server $address --events builtin.raw --model builtin --backend loihi2 =="
  ./build/cli/neuropose stream --server "$address" --events "$out/builtin.raw" \
    --model builtin --stride 10 --backend loihi2 >"$out/event-stream.jsonl"
  echo "first result line:"
  head -1 "$out/event-stream.jsonl" | cut -c1-400
  kill -TERM "$daemon_pid"
  wait "$daemon_pid"
  cat "$out/daemon.err"
}

# TSan for the concurrent parts: the access queue, the daemon and its event streams
# (tests/tsan.supp says why gRPC's own internals are excluded). Only their test programs are
# built. With debug info: the suppressions match gRPC's inlined header code by file name.
readonly TSAN_TESTS=(access_queue_test solve_jobs_test daemon_api_test daemon_scheduling_test
  daemon_security_test daemon_lifecycle_test event_stream_test event_stream_fuzz_test
  stream_hardening_test api_fuzz_replay_test client_test tracking_stream_test)
run_tsan() {
  # clang++ for the lock-annotation check (thread_safety_test); the TSan build itself is GCC's.
  apt_install_missing clang
  cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DNEUROPOSE_WERROR=ON \
    -DNEUROPOSE_SANITIZE=thread -DNEUROPOSE_BUILD_BENCHMARKS=OFF >/dev/null
  cmake --build build-tsan -j "$JOBS" --target "${TSAN_TESTS[@]}" neuropose
  TSAN_OPTIONS="halt_on_error=1 ignore_noninstrumented_modules=1 report_mutex_bugs=0 suppressions=$PWD/tests/tsan.supp" \
    NEUROPOSE_TEST_TIME_SCALE=20 ctest --test-dir build-tsan --output-on-failure -j "$JOBS" \
    -R 'AccessQueue|SolveJobs|Daemon|EventStream|StreamHardening|FaultyBackend|ClientTest|TrackingStream|api_fuzz_replay|thread_safety'
}

command="${1:-demo}"
install_missing_packages
case "$command" in
  demo)
    build build
    ./build/cli/neuropose demo
    run_service_demo
    ;;
  test)
    build build
    ctest --test-dir build --output-on-failure -j "$JOBS"
    ;;
  sanitize)
    build build-asan -DNEUROPOSE_SANITIZE=address,undefined -DNEUROPOSE_BUILD_BENCHMARKS=OFF
    # The image, manifest and unit tests run no instrumented code (the image holds the release
    # daemon, which needs no sanitizer runtime), so they are left to `test`.
    ASAN_OPTIONS=detect_leaks=1 NEUROPOSE_TEST_TIME_SCALE=5 \
      ctest --test-dir build-asan --output-on-failure -j "$JOBS" \
      -E '^deploy_(image|k8s|systemd)_test$'
    run_tsan
    ;;
  tsan)
    run_tsan
    ;;
  bench)
    build build
    ./build/bench/neuropnp_bench
    ./build/bench/service_bench
    ./build/bench/events_bench
    ./build/bench/sim_bench
    ./build/bench/spose_bench
    ;;
  train)
    # SPose's trainer needs Debian's libtorch: installed for this verb only. Further arguments
    # go to the trainer (e.g. --out models/builtin --epochs 20).
    apt_install_missing libtorch-dev
    cmake -S . -B build-train -G Ninja -DCMAKE_BUILD_TYPE=Release -DNEUROPOSE_WERROR=ON \
      -DNEUROPOSE_TRAINING=ON -DNEUROPOSE_BUILD_BENCHMARKS=OFF >/dev/null
    cmake --build build-train -j "$JOBS" --target neuropose_train_spose
    shift
    ./build-train/training/neuropose_train_spose "$@"
    ;;
  build)
    build build
    ;;
  fuzz)
    # libFuzzer needs clang and its runtime: installed for this verb only.
    apt_install_missing clang libclang-rt-14-dev
    # Coverage, ASan and UBSan over the whole tree (NEUROPOSE_FUZZ, CMakeLists.txt); only the
    # fuzzers and the seed writer are built.
    CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DNEUROPOSE_WERROR=ON -DNEUROPOSE_FUZZ=ON -DNEUROPOSE_BUILD_BENCHMARKS=OFF >/dev/null
    read -r -a fuzzers <<<"${NEUROPOSE_FUZZERS:-evt2_fuzzer evt3_fuzzer csv_fuzzer aedat4_fuzzer api_fuzzer}"
    cmake --build build-fuzz -j "$JOBS" --target "${fuzzers[@]}" make_fuzz_seeds
    # Seeds from our encoders, and the first bytes of the real recordings when they are here.
    # libFuzzer adds what it finds to the same folders, so a later run starts from there.
    seed_args=(build-fuzz/fuzz-corpus)
    [ -d ../shared/data/events ] && seed_args+=(../shared/data)
    ./build-fuzz/fuzz/make_fuzz_seeds "${seed_args[@]}"
    # The API fuzzer also starts from the inputs that once broke it (fuzz/corpus/api).
    mkdir -p build-fuzz/fuzz-corpus/api_fuzzer
    cp -n fuzz/corpus/api/* build-fuzz/fuzz-corpus/api_fuzzer/ 2>/dev/null || true
    for fuzzer in "${fuzzers[@]}"; do
      mkdir -p "build-fuzz/fuzz-crashes/$fuzzer" build-fuzz/fuzz-logs
      log="build-fuzz/fuzz-logs/$fuzzer.log"
      extra=()
      # The API fuzzer's daemon lives across inputs, so per-input leak checks would only see
      # its caches; the soak (bench/soak.sh) watches its memory instead. Its inputs touch ~50k
      # features each: the entropic schedule's per-run bookkeeping of them halved its rate (perf).
      [ "$fuzzer" = api_fuzzer ] && extra=(-detect_leaks=0 -timeout=120 -entropic=0)
      echo "== $fuzzer, ${NEUROPOSE_FUZZ_SECONDS:-60} s (log: $log) =="
      if ! ./build-fuzz/fuzz/"$fuzzer" -max_total_time="${NEUROPOSE_FUZZ_SECONDS:-60}" \
        -print_final_stats=1 -artifact_prefix="build-fuzz/fuzz-crashes/$fuzzer/" "${extra[@]}" \
        "build-fuzz/fuzz-corpus/$fuzzer" >"$log" 2>&1; then
        tail -n 40 "$log" >&2
        crash="$(sed -n 's/.*Test unit written to //p' "$log" | tail -n 1)"
        echo "fuzz: $fuzzer failed; the input: ${crash:-see $log}" >&2
        echo "fuzz: replay it with ./build-fuzz/fuzz/$fuzzer ${crash:-FILE}" >&2
        exit 1
      fi
      grep -E '^#[0-9]+[[:space:]]+DONE|^stat::(number_of_executed_units|average_exec_per_sec)' \
        "$log"
    done
    ;;
  *)
    echo "usage: tools/setup.sh demo|test|sanitize|tsan|bench|build|fuzz|train" >&2
    exit 1
    ;;
esac
