"""The Python client against a real neuroposed on loopback (NEUROPOSED names the binary)."""
import asyncio
import json
import os
import pathlib
import re
import subprocess
import time

import grpc
import numpy as np
import pytest

import neuropose
import neuropose.aio
from neuropose.v1 import pose_service_pb2 as pb
from neuropose.v1 import pose_service_pb2_grpc as pb_grpc

DAEMON = os.environ.get("NEUROPOSED", "")
NOWHERE = "127.0.0.1:1"  # nothing listens: a call that reached the network fails UNAVAILABLE


def start_daemon(tmp_path, config=None):
    args = [DAEMON, "--listen", "127.0.0.1:0", "--metrics-listen", "off"]
    if config is not None:
        path = tmp_path / "config.json"
        path.write_text(json.dumps(config))
        args += ["--config", str(path)]
    out = tmp_path / "daemon.out"
    process = subprocess.Popen(args, stdout=out.open("w"), stderr=subprocess.STDOUT)
    for _ in range(200):
        match = re.search(r"^neuroposed: serving on (\S+)$", out.read_text(), re.M)
        if match:
            return process, match.group(1)
        if process.poll() is not None:
            break
        time.sleep(0.05)
    process.kill()
    raise RuntimeError("neuroposed did not start: " + out.read_text())


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    if not DAEMON:
        pytest.skip("NEUROPOSED is not set")
    process, address = start_daemon(tmp_path_factory.mktemp("daemon"))
    yield address
    process.terminate()
    assert process.wait(timeout=30) == 0


def rotation(a, b):
    Ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    Rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    return Ry @ Rx


def scene(seed=0, n=16, outliers=(3, 9)):
    """A random object seen at a known pose, with `outliers` moved 60-120 px."""
    rng = np.random.default_rng(seed)
    K = np.array([[600.0, 0, 320], [0, 600, 240], [0, 0, 1]])
    R, t = rotation(*rng.uniform(-0.5, 0.5, 2)), np.array([0.05, -0.02, 0.8])
    X = rng.uniform(-0.1, 0.1, (n, 3))
    c = (K @ (X @ R.T + t).T).T
    x = c[:, :2] / c[:, 2:]
    for i in outliers:
        x[i] += rng.choice([-1, 1], 2) * rng.uniform(60, 120, 2)
    return neuropose.Problem(K=K, points3d=X, points2d=x, id=f"scene-{seed}", threshold_px=4), R, t


def rotation_error_deg(Ra, Rb):
    return np.degrees(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1)))


def test_solve_gives_pose_inliers_and_energy(daemon):
    with neuropose.Client(daemon) as client:
        for backend in ("cpu", "loihi2", "opencv-epnp"):
            problem, R, t = scene()
            result = client.solve(problem, backend=backend, seed=1)
            assert result.ok and result.backend == backend and result.id == "scene-0"
            assert rotation_error_deg(result.R, R) < 1.0
            assert np.linalg.norm(result.t - t) < 1e-2
            assert 3 not in result.inliers and 9 not in result.inliers
            assert len(result.inliers) >= 12
            assert result.energy.joules > 0 and result.energy.source in ("measured", "modeled")
            assert result.total_ms >= result.compute_ms
            assert result.proto.HasField("pose") and result.proto.HasField("figures")
            assert result.covariance.shape == (6, 6)
            assert np.allclose(result.covariance, result.covariance.T)
            assert np.all(np.linalg.eigvalsh(result.covariance) > 0)
            assert 0 < result.confidence <= 1


def raw_refusal(address, request):
    """The daemon's own answer to a request sent as it is (no client-side checks)."""
    with grpc.insecure_channel(address) as channel:
        with pytest.raises(grpc.RpcError) as refused:
            pb_grpc.PoseServiceStub(channel).SolvePnP(request, timeout=30)
    return refused.value.code(), refused.value.details()


def test_malformed_problems_are_refused_unsent_in_the_daemons_words(daemon):
    good, _, _ = scene()
    flat = neuropose._wire.request_proto(good, pb.SolveOptions())
    variants = {}

    def variant(what, change):
        request = pb.SolveRequest()
        request.CopyFrom(flat)
        change(request)
        variants[what] = request

    variant("NaN pixel", lambda r: r.correspondences.points2d.__setitem__(3, float("nan")))
    variant("one 3D point fewer", lambda r: [r.correspondences.points3d.pop() for _ in range(3)])
    variant("five points", lambda r: (r.correspondences.ClearField("points2d"),
                                      r.correspondences.points2d.extend(flat.correspondences.points2d[:10]),
                                      r.correspondences.ClearField("points3d"),
                                      r.correspondences.points3d.extend(flat.correspondences.points3d[:15])))
    variant("K of 8 values", lambda r: r.correspondences.camera.k.pop())
    variant("infinite K", lambda r: r.correspondences.camera.k.__setitem__(0, float("inf")))
    variant("negative threshold", lambda r: setattr(r.correspondences, "threshold_px", -1.0))
    variant("weights of the wrong length", lambda r: r.correspondences.weights.extend([1.0]))
    variant("an id of 300 bytes", lambda r: setattr(r, "id", "x" * 300))
    variant("15 distortion values", lambda r: r.correspondences.camera.distortion.extend([0.0] * 15))
    with neuropose.Client(daemon) as client, neuropose.Client(NOWHERE, retries=0) as nowhere:
        for what, request in variants.items():
            code, message = raw_refusal(daemon, request)
            assert code == grpc.StatusCode.INVALID_ARGUMENT, what
            for c in (client, nowhere):
                with pytest.raises(neuropose.StatusError) as refused:
                    c.solve(request)
                assert refused.value.code == grpc.StatusCode.INVALID_ARGUMENT, what
                assert refused.value.message == message, what
        # Arrays of the wrong shape: the same words as for a wire length that is not points.
        for field, bad, words in (("points2d", np.zeros((16, 3)), "points2d: needs (u, v) pairs"),
                                  ("points3d", np.zeros((16, 2)), "points3d: needs (X, Y, Z) triples"),
                                  ("K", np.eye(2), "camera.k: needs 9 values (3x3 row-major), got 4")):
            problem, _, _ = scene()
            setattr(problem, field, bad)
            with pytest.raises(neuropose.StatusError) as refused:
                nowhere.solve(problem)
            assert (refused.value.code, refused.value.message) == (grpc.StatusCode.INVALID_ARGUMENT, words)
        problem, _, _ = scene()
        problem.points3d = problem.points3d.astype(object)
        problem.points3d[0, 0] = "x"
        with pytest.raises(neuropose.StatusError):
            nowhere.solve(problem)


def test_daemon_errors_keep_their_code_and_message(daemon):
    problem, _, _ = scene()
    with neuropose.Client(daemon) as client:
        with pytest.raises(neuropose.StatusError) as unknown:
            client.solve(problem, backend="abacus")
        request = neuropose._wire.request_proto(problem, pb.SolveOptions(backend="abacus"))
        assert (unknown.value.code, unknown.value.message) == raw_refusal(daemon, request)
        with pytest.raises(neuropose.StatusError) as classical:
            client.solve(problem, backend="opencv-epnp", network="v2")
        assert classical.value.code == grpc.StatusCode.INVALID_ARGUMENT
    with neuropose.Client(NOWHERE, retries=0) as nowhere:
        with pytest.raises(neuropose.StatusError) as unavailable:
            nowhere.solve(problem)
        assert unavailable.value.code == grpc.StatusCode.UNAVAILABLE
    for bad in ("", "127.0.0.1:0", "127.0.0.1:99999", "127.0.0.1:port"):
        with pytest.raises(neuropose.StatusError) as refused:
            neuropose.Client(bad)
        assert refused.value.code == grpc.StatusCode.INVALID_ARGUMENT
    with pytest.raises(neuropose.StatusError):
        neuropose.Client("127.0.0.1:50051", retries=5)
    with pytest.raises(neuropose.StatusError):
        neuropose.Client("127.0.0.1:50051", cert_chain=b"x")


def test_tokens(tmp_path):
    if not DAEMON:
        pytest.skip("NEUROPOSED is not set")
    process, address = start_daemon(tmp_path, {
        "auth": {"tokens": [{"token": "robot-secret-0123456789", "client": "robot"}]}})
    try:
        problem, _, _ = scene()
        with neuropose.Client(address) as anonymous:
            with pytest.raises(neuropose.StatusError) as refused:
                anonymous.solve(problem)
            assert refused.value.code == grpc.StatusCode.UNAUTHENTICATED
        with neuropose.Client(address, token="robot-secret-0123456789") as robot:
            assert robot.solve(problem).ok
    finally:
        process.terminate()
        process.wait(timeout=30)


def test_stream_answers_in_order_with_refusals_in_their_place(daemon):
    frames = []
    for i in range(10):
        problem, _, _ = scene(seed=i)
        if i == 4:
            problem.points2d = problem.points2d[:5]  # refused here; the stream goes on
        frames.append(problem)
    with neuropose.Client(daemon) as client:
        results = list(client.stream(iter(frames), backend="opencv-epnp"))
    assert [r.id for r in results] == [f"scene-{i}" for i in range(10)]
    assert [r.ok for r in results] == [i != 4 for i in range(10)]
    assert results[4].code == grpc.StatusCode.INVALID_ARGUMENT
    assert results[4].message == "points2d has 5 points, points3d 16"
    assert [r.sequence for r in results if r.ok] == list(range(1, 10))
    # Bad event chunks and strange frames are answered in their place too, and an iterator
    # that fails ends the stream with its own exception after the answers.
    bad_events = neuropose.Events(t_us=np.arange(3), x=np.zeros(2), y=np.zeros(3), on=np.zeros(3))
    with neuropose.Client(daemon) as client:
        results = list(client.stream([scene()[0], bad_events, "nonsense", scene(1)[0]],
                                     backend="opencv-epnp"))
    assert [r.ok for r in results] == [True, False, False, True]
    assert results[1].message == "events: t_us, x, y and on need one length"
    assert results[2].message == "frame: a Problem, Events or PoseFrame, not str"

    def failing():
        yield scene()[0]
        raise RuntimeError("camera unplugged")

    with neuropose.Client(daemon) as client:
        seen = []
        with pytest.raises(RuntimeError, match="camera unplugged"):
            for result in client.stream(failing(), backend="opencv-epnp"):
                seen.append(result)
        assert len(seen) == 1 and seen[0].ok
    # A frame the daemon refuses is answered in band too.
    with neuropose.Client(daemon) as client:
        results = list(client.stream([scene()[0]], backend="abacus"))
    assert len(results) == 1 and not results[0].ok and "abacus" in results[0].message


def test_event_chunks_get_an_answer_per_stack(daemon):
    with neuropose.Client(daemon) as client:
        models = {m.name: m for m in client.models().models}
        assert "builtin" in models
        model = models["builtin"]
        rng = np.random.default_rng(0)
        chunks = []
        for k in range(20):  # 200 ms in chunks of 10 ms
            t = np.sort(rng.integers(k * 10_000, (k + 1) * 10_000, 2000))
            chunks.append(neuropose.Events(t_us=t, x=rng.integers(0, model.sensor_width, t.size),
                                           y=rng.integers(0, model.sensor_height, t.size),
                                           on=rng.integers(0, 2, t.size)))
        results = list(client.stream(chunks, backend="cpu", model="builtin", stride=5))
    assert results
    assert [r.proto.stack.index for r in results] == list(range(len(results)))
    assert all(r.proto.stack.model == "builtin" for r in results)


def test_listings_health_and_version(daemon):
    with neuropose.Client(daemon) as client:
        backends = client.backends()
        assert backends.server.version == neuropose.__version__
        assert {b.name for b in backends.backends} >= {"cpu", "loihi2"}
        assert client.health() == "SERVING"
        assert client.health("neuropose.v1.PoseService") == "SERVING"
        with pytest.raises(neuropose.StatusError) as unknown:
            client.health("no.such.Service")
        assert unknown.value.code == grpc.StatusCode.NOT_FOUND
    version_file = pathlib.Path(__file__).resolve().parents[2] / "CMakeLists.txt"
    if version_file.exists():
        assert f"VERSION {neuropose.__version__} " in version_file.read_text()


def test_asyncio_client(daemon):
    async def run():
        async with neuropose.aio.AsyncClient(daemon) as client:
            problem, R, _ = scene()
            result = await client.solve(problem, backend="opencv-epnp")
            assert rotation_error_deg(result.R, R) < 1.0

            async def frames():
                for i in range(6):
                    yield scene(seed=i)[0]
                    await asyncio.sleep(0)

            results = [r async for r in client.stream(frames(), backend="opencv-epnp")]
            assert [r.sequence for r in results] == list(range(1, 7))
            assert all(r.ok for r in results)
            assert await client.health() == "SERVING"
            with pytest.raises(neuropose.StatusError) as refused:
                await client.solve(problem, backend="abacus")
            assert refused.value.code != grpc.StatusCode.OK

    asyncio.run(run())
