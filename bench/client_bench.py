#!/usr/bin/python3
"""The Python client against the C++ client on the same daemon (issue 18's targets): the
per-request overhead of a unary solve (p50, Python minus C++, target <= 0.3 ms) and a stream's
frames per second with the client on one core (target >= 1,000).

    python3 -m venv --system-site-packages V && V/bin/pip install --no-build-isolation ./python
    V/bin/python bench/client_bench.py build/server/neuroposed build/bench/client_latency

The daemon runs on core 0, the clients on core 1 (os.sched_setaffinity); C++ and Python take
turns in rounds so that drift hits both alike.
"""
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import neuropose

ROUNDS, CALLS, STREAM_FRAMES = 5, 500, 5000


def scene():
    """The same problem as client_latency.cc: 16 points, two outliers."""
    rng = np.random.default_rng(0)
    K = np.array([[600.0, 0, 320], [0, 600, 240], [0, 0, 1]])
    a, b = 0.3, -0.2
    Ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    Rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    X = rng.uniform(-0.1, 0.1, (16, 3))
    c = (K @ (X @ (Ry @ Rx).T + [0.05, -0.02, 0.8]).T).T
    x = c[:, :2] / c[:, 2:]
    x[3] += [80, -60]
    x[9] += [-120, 40]
    return neuropose.Problem(K=K, points3d=X, points2d=x, threshold_px=4)


def python_p50(client, problem):
    for _ in range(20):
        client.solve(problem, backend="opencv-epnp", seed=1)
    ms = []
    for _ in range(CALLS):
        start = time.perf_counter()
        client.solve(problem, backend="opencv-epnp", seed=1)
        ms.append((time.perf_counter() - start) * 1e3)
    return statistics.median(ms)


def main():
    daemon_bin, latency_bin = sys.argv[1:3]
    cores = sorted(os.sched_getaffinity(0))
    with tempfile.TemporaryDirectory() as work:
        out = open(os.path.join(work, "daemon.out"), "w")
        config = os.path.join(work, "config.json")
        # opencv-epnp with as many workers as the stream needs to outrun one client core.
        with open(config, "w") as f:
            json.dump({"backends": [{"name": "opencv-epnp", "workers": 2}],
                       "streams": {"max_in_flight": 64}}, f)
        daemon = subprocess.Popen([daemon_bin, "--config", config, "--listen", "127.0.0.1:0",
                                   "--metrics-listen", "off"], stdout=out, stderr=subprocess.STDOUT,
                                  preexec_fn=lambda: os.sched_setaffinity(0, {cores[0]}))
        try:
            address = None
            for _ in range(100):
                m = re.search(r"^neuroposed: serving on (\S+)$",
                              open(os.path.join(work, "daemon.out")).read(), re.M)
                if m:
                    address = m.group(1)
                    break
                time.sleep(0.1)
            assert address, open(os.path.join(work, "daemon.out")).read()
            os.sched_setaffinity(0, {cores[-1]})
            problem = scene()
            cpp, py = [], []
            with neuropose.Client(address) as client:
                for _ in range(ROUNDS):
                    line = subprocess.run([latency_bin, address, str(CALLS)], check=True,
                                          capture_output=True, text=True,
                                          preexec_fn=lambda: os.sched_setaffinity(0, {cores[-1]})).stdout
                    cpp.append(json.loads(line)["p50_ms"])
                    py.append(python_p50(client, problem))
                frames = [problem] * STREAM_FRAMES
                cpu0, wall0 = time.process_time(), time.perf_counter()
                answered = sum(1 for r in client.stream(frames, backend="opencv-epnp") if r.ok)
                cpu1, wall1 = time.process_time(), time.perf_counter()
        finally:
            daemon.terminate()
            daemon.wait(timeout=30)
    print(json.dumps({
        "cpp_p50_ms_per_round": cpp, "python_p50_ms_per_round": py,
        "cpp_p50_ms": statistics.median(cpp), "python_p50_ms": statistics.median(py),
        "python_overhead_p50_ms": statistics.median(p - c for p, c in zip(py, cpp)),
        "stream_frames": STREAM_FRAMES, "stream_answered": answered,
        "stream_frames_per_s_wall": answered / (wall1 - wall0),
        "stream_client_cpu_s": cpu1 - cpu0,
        "stream_frames_per_client_cpu_s": answered / max(cpu1 - cpu0, 1e-9)}, indent=1))


if __name__ == "__main__":
    main()
