"""Between numpy arrays and the wire messages, with the daemon's checks in the daemon's words.

The checks mirror proto/request_checks.cc in its order and wording, so that a malformed
problem gets the same INVALID_ARGUMENT message whether this client or the daemon refuses it;
the daemon checks the geometry beyond them (collinear points, K's form) and its answer comes
back as a StatusError with its own message.
"""
from __future__ import annotations

import dataclasses
from typing import Optional, Sequence

import grpc
import numpy as np

from neuropose.v1 import pose_service_pb2 as pb

MIN_CORRESPONDENCES = 6  # geometry/problem_validation.h: a 12-parameter DLT needs 6


class StatusError(Exception):
    """A call the daemon refused or could not run, or a problem refused before sending.

    `code` is the gRPC status code and `message` the daemon's words (or, for a problem
    refused here, the words the daemon uses for it).
    """

    def __init__(self, code: grpc.StatusCode, message: str):
        super().__init__(f"{code.name}: {message}")
        self.code = code
        self.message = message


@dataclasses.dataclass
class Problem:
    """A PnP problem: pixels x_i ~ project(K, distortion, R X_i + t), some of them outliers."""

    K: np.ndarray                      # 3x3
    points3d: np.ndarray               # N x 3, object frame (t comes in its unit)
    points2d: np.ndarray               # N x 2, pixels
    id: str = ""
    threshold_px: float = 0.0          # 0: the daemon's default
    distortion: Sequence[float] = ()   # OpenCV's order
    weights: Optional[np.ndarray] = None  # prior per correspondence, in [0, 1e12]


@dataclasses.dataclass
class Events:
    """A chunk of event-camera events, in time order (arrays of one length)."""

    t_us: np.ndarray
    x: np.ndarray
    y: np.ndarray
    on: np.ndarray  # polarity


@dataclasses.dataclass
class Energy:
    joules: float
    source: str  # "measured" or "modeled"
    detail: str  # how it was measured, or the model's constants and their sources


@dataclasses.dataclass
class Result:
    """One answer. `ok` is False for a stream frame that failed (code and message say why)."""

    ok: bool
    code: grpc.StatusCode
    message: str
    id: str
    sequence: int
    backend: str
    R: np.ndarray        # 3x3: x_camera = R @ X_object + t
    t: np.ndarray        # 3
    inliers: np.ndarray  # indices into the problem's points
    # 6x6 covariance of the error e = [delta; tau]: R_true = expm([delta]x) @ R,
    # t_true = t + tau (radians; the unit of points3d); None when the inliers cannot give one.
    covariance: Optional[np.ndarray]
    confidence: float    # in [0, 1]; 0 without a covariance
    energy: Energy
    queue_ms: float
    compute_ms: float
    total_ms: float
    proto: pb.PoseResult  # everything the daemon sent: figures, chip, stack, SPose


def _invalid(message: str) -> StatusError:
    return StatusError(grpc.StatusCode.INVALID_ARGUMENT, message)


def _array(values, what: str) -> np.ndarray:
    try:
        return np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise _invalid(f"{what}: values must be numbers") from None


def _flat(values, what: str) -> np.ndarray:
    return _array(values, what).ravel()


def check_problem(problem: Problem) -> tuple:
    """The problem's flat arrays, or StatusError(INVALID_ARGUMENT) in the daemon's words."""
    if len(problem.id.encode()) > 256:
        raise _invalid("id: longer than 256 bytes")
    k = _flat(problem.K, "camera.k")
    if k.size != 9:
        raise _invalid(f"camera.k: needs 9 values (3x3 row-major), got {k.size}")
    if not np.isfinite(k).all():
        raise _invalid("camera.k: values must be finite")
    distortion = _flat(problem.distortion, "camera.distortion")
    if distortion.size > 14:
        raise _invalid("camera.distortion: more than 14 values")
    if not np.isfinite(distortion).all():
        raise _invalid("camera.distortion: values must be finite")
    # The wire carries flat arrays; here a wrong shape is refused as the daemon refuses a
    # length that is not a whole number of points.
    points2d = _array(problem.points2d, "points2d")
    if points2d.ndim != 2 or points2d.shape[1] != 2:
        if points2d.size != 0:
            raise _invalid("points2d: needs (u, v) pairs")
        points2d = points2d.reshape(0, 2)
    points3d = _array(problem.points3d, "points3d")
    if points3d.ndim != 2 or points3d.shape[1] != 3:
        if points3d.size != 0:
            raise _invalid("points3d: needs (X, Y, Z) triples")
        points3d = points3d.reshape(0, 3)
    n = points2d.shape[0]
    if n != points3d.shape[0]:
        raise _invalid(f"points2d has {n} points, points3d {points3d.shape[0]}")
    if not (np.isfinite(points2d).all() and np.isfinite(points3d).all()):
        raise _invalid("points: coordinates must be finite")
    threshold = float(problem.threshold_px)
    if not np.isfinite(threshold) or threshold < 0:
        raise _invalid("threshold_px: must be >= 0 (0 for the daemon's default)")
    if n < MIN_CORRESPONDENCES:
        raise _invalid(f"need at least {MIN_CORRESPONDENCES} correspondences, got {n}")
    weights = None
    if problem.weights is not None and len(problem.weights) > 0:
        weights = _flat(problem.weights, "weights")
        if weights.size != n:
            raise _invalid(f"weights has {weights.size} entries for {n} correspondences")
    return k, distortion, points2d, points3d, threshold, weights


def options_proto(backend="", network="", priority=0, fallback_to_cpu=False, seed=0):
    return pb.SolveOptions(backend=backend, network=network, priority=priority,
                           fallback_to_cpu=fallback_to_cpu, seed=seed)


def request_proto(problem: Problem, options: pb.SolveOptions) -> pb.SolveRequest:
    k, distortion, points2d, points3d, threshold, weights = check_problem(problem)
    correspondences = pb.Correspondences(
        camera=pb.Camera(k=k.tolist(), distortion=distortion.tolist()),
        points2d=points2d.ravel().tolist(), points3d=points3d.ravel().tolist(),
        threshold_px=threshold)
    if weights is not None:
        correspondences.weights.extend(weights.tolist())
    return pb.SolveRequest(id=problem.id, options=options, correspondences=correspondences)


def events_proto(events: Events) -> pb.PackedEvents:
    t_us = np.asarray(events.t_us, dtype=np.int64).ravel()
    x = np.asarray(events.x).ravel()
    y = np.asarray(events.y).ravel()
    on = np.asarray(events.on).ravel()
    if not (t_us.size == x.size == y.size == on.size):
        raise _invalid("events: t_us, x, y and on need one length")
    if (x < 0).any() or (y < 0).any():
        raise _invalid("events: x and y must be >= 0")
    return pb.PackedEvents(t_us=t_us.tolist(), x=x.astype(np.uint32).tolist(),
                           y=y.astype(np.uint32).tolist(), on=on.astype(bool).tolist())


def result_from_proto(message: pb.PoseResult) -> Result:
    code = _code(message.status.code)
    pose = message.pose
    R = (np.array(pose.rotation, dtype=np.float64).reshape(3, 3)
         if len(pose.rotation) == 9 else np.eye(3))
    t = (np.array(pose.translation, dtype=np.float64)
         if len(pose.translation) == 3 else np.zeros(3))
    return Result(ok=code == grpc.StatusCode.OK, code=code, message=message.status.message,
                  id=message.id, sequence=message.sequence, backend=message.backend, R=R, t=t,
                  inliers=np.array(message.inliers, dtype=np.int64),
                  covariance=(np.array(message.uncertainty.covariance).reshape(6, 6)
                              if len(message.uncertainty.covariance) == 36 else None),
                  confidence=message.uncertainty.confidence,
                  energy=Energy(message.energy.joules, message.energy.source,
                                message.energy.detail),
                  queue_ms=message.timing.queue_ms, compute_ms=message.timing.compute_ms,
                  total_ms=message.timing.total_ms, proto=message)


_CODES = {code.value[0]: code for code in grpc.StatusCode}


def _code(number: int) -> grpc.StatusCode:
    return _CODES.get(number, grpc.StatusCode.UNKNOWN)


def refused_result(error: StatusError, problem_id: str) -> Result:
    """A frame refused before sending, as an answer in its place in the stream."""
    return Result(ok=False, code=error.code, message=error.message, id=problem_id, sequence=0,
                  backend="", R=np.eye(3), t=np.zeros(3), inliers=np.zeros(0, dtype=np.int64),
                  covariance=None, confidence=0.0, energy=Energy(0.0, "", ""), queue_ms=0.0, compute_ms=0.0, total_ms=0.0,
                  proto=pb.PoseResult(id=problem_id))


def retry_service_config(retries: int) -> str:
    """gRPC's retry policy for the idempotent unary calls (as the C++ client's)."""
    names = ", ".join(f'{{"service": "neuropose.v1.PoseService", "method": "{m}"}}'
                      for m in ("SolvePnP", "ListBackends", "ListModels"))
    return ('{"methodConfig": [{"name": [' + names + '], "retryPolicy": {"maxAttempts": '
            f'{retries + 1}, "initialBackoff": "0.05s", "maxBackoff": "1s", '
            '"backoffMultiplier": 2, "retryableStatusCodes": ["UNAVAILABLE", "CANCELLED"]}}]}')


def _health_messages():
    """grpc.health.v1's two messages, built from their descriptor in a pool of their own:
    Debian ships no grpc_health module, and generated code would register grpc.health.v1 in
    the default pool beside any other copy of it."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    file = descriptor_pb2.FileDescriptorProto(name="grpc/health/v1/health.proto",
                                              package="grpc.health.v1", syntax="proto3")
    field = descriptor_pb2.FieldDescriptorProto
    file.message_type.add(name="HealthCheckRequest").field.add(
        name="service", number=1, type=field.TYPE_STRING, label=field.LABEL_OPTIONAL)
    file.message_type.add(name="HealthCheckResponse").field.add(
        name="status", number=1, type=field.TYPE_INT32, label=field.LABEL_OPTIONAL)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    factory = message_factory.MessageFactory(pool)
    return tuple(factory.GetPrototype(pool.FindMessageTypeByName(f"grpc.health.v1.{name}"))
                 for name in ("HealthCheckRequest", "HealthCheckResponse"))


# The response's status enum is read as its number (an enum and an int32 share the wire form).
HealthCheckRequest, HealthCheckResponse = _health_messages()
SERVING_NAMES = {0: "UNKNOWN", 1: "SERVING", 2: "NOT_SERVING", 3: "SERVICE_UNKNOWN"}


def health_status(response) -> str:
    """The status name of a HealthCheckResponse."""
    return SERVING_NAMES.get(response.status, "UNKNOWN")


def solve_request(problem, options: pb.SolveOptions) -> pb.SolveRequest:
    """The request solve() sends for a Problem, or a caller's SolveRequest checked as the
    daemon checks it; StatusError(INVALID_ARGUMENT) when malformed."""
    if isinstance(problem, pb.SolveRequest):
        c = problem.correspondences
        p2 = np.array(c.points2d, dtype=np.float64)
        p3 = np.array(c.points3d, dtype=np.float64)
        check_problem(Problem(K=np.array(c.camera.k, dtype=np.float64), id=problem.id,
                              points2d=p2.reshape(-1, 2) if p2.size % 2 == 0 else p2,
                              points3d=p3.reshape(-1, 3) if p3.size % 3 == 0 else p3,
                              threshold_px=c.threshold_px, distortion=list(c.camera.distortion),
                              weights=np.array(c.weights) if len(c.weights) else None))
        return problem
    return request_proto(problem, options)
