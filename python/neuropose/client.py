"""The synchronous client: Client(address).solve(...), .stream(...), .backends(), .health()."""
from __future__ import annotations

import collections
import threading
from typing import Iterable, Iterator, List, Optional, Union

import grpc

from neuropose import _wire
from neuropose._wire import Events, Problem, Result, StatusError
from neuropose.v1 import pose_service_pb2 as pb
from neuropose.v1 import pose_service_pb2_grpc as pb_grpc

Frame = Union[Problem, Events, pb.PoseFrame]


def channel_options(retries: int):
    if not 0 <= retries <= 4:
        raise StatusError(grpc.StatusCode.INVALID_ARGUMENT, "retries: must be 0..4")
    options = [("grpc.max_receive_message_length", 64 << 20)]
    if retries > 0:
        options += [("grpc.enable_retries", 1),
                    ("grpc.service_config", _wire.retry_service_config(retries))]
    return options


def credentials(root_certs: Optional[bytes], cert_chain: Optional[bytes],
                private_key: Optional[bytes]):
    if (cert_chain is None) != (private_key is None):
        raise StatusError(grpc.StatusCode.INVALID_ARGUMENT,
                          "tls: a certificate chain and a private key go together")
    if root_certs is None:
        if cert_chain is not None:
            raise StatusError(grpc.StatusCode.INVALID_ARGUMENT,
                              "tls: client certificates need the CA")
        return None
    return grpc.ssl_channel_credentials(root_certs, private_key, cert_chain)


def check_address(address: str) -> None:
    """HOST:PORT needs a port of 1..65535 (gRPC would take it modulo 2^16); URIs are gRPC's."""
    if not address:
        raise StatusError(grpc.StatusCode.INVALID_ARGUMENT, "address: empty (HOST:PORT or a URI)")
    if ":" not in address or "://" in address or address.startswith(
            ("unix:", "dns:", "ipv4:", "ipv6:")):
        return
    port = address.rsplit(":", 1)[1]
    if not (port.isdigit() and len(port) <= 5 and 1 <= int(port) <= 65535):
        raise StatusError(grpc.StatusCode.INVALID_ARGUMENT,
                          f"address {address[:256]}: the port must be 1..65535")


def connection_settings(address, token, client_name, root_certs, cert_chain, private_key,
                        server_name, retries):
    """The channel options, TLS credentials (None: plaintext) and call metadata of a client;
    StatusError(INVALID_ARGUMENT) for a malformed address or option."""
    check_address(address)
    options = channel_options(retries)
    tls = credentials(root_certs, cert_chain, private_key)
    if server_name:
        options.append(("grpc.ssl_target_name_override", server_name))
    metadata = []
    if token:
        metadata.append(("authorization", "Bearer " + token))
    if client_name:
        metadata.append(("x-neuropose-client", client_name))
    return options, tls, metadata


class _StreamOrder:
    """Frames refused before sending are answered in their place: after the answers of the
    frames sent before them. The request iterator runs on a gRPC thread, hence the lock."""

    def __init__(self):
        self._lock = threading.Lock()
        self._refused = collections.deque()  # (sequence sent before it, Result)
        self.sequence = 0
        # What the caller's frames raised: the stream half-closes, answers what was sent, and
        # stream() raises it then.
        self.failure: Optional[BaseException] = None

    def refuse(self, result: Result):
        with self._lock:
            self._refused.append((self.sequence, result))

    def before(self, sequence: Optional[int]) -> List[Result]:
        """The refused frames that come before the answer to `sequence` (None: all)."""
        out = []
        with self._lock:
            while self._refused and (sequence is None or self._refused[0][0] < sequence):
                out.append(self._refused.popleft()[1])
        return out


def frame_proto(frame: Frame, order: _StreamOrder, options: pb.SolveOptions, model: str,
                stride: int, first_events: List[bool]) -> Optional[pb.PoseFrame]:
    """The wire frame for `frame`, numbered; None (and an answer queued) if refused here."""
    if isinstance(frame, pb.PoseFrame):
        message = pb.PoseFrame()
        message.CopyFrom(frame)
    else:
        try:
            if isinstance(frame, Events):
                message = pb.PoseFrame(events=pb.EventChunk(packed=_wire.events_proto(frame)))
                if first_events[0]:
                    message.events.model = model
                    message.events.options.CopyFrom(options)
                    message.events.stride = stride
            elif isinstance(frame, Problem):
                message = pb.PoseFrame(request=_wire.request_proto(frame, options))
            else:
                raise StatusError(grpc.StatusCode.INVALID_ARGUMENT,
                                  f"frame: a Problem, Events or PoseFrame, not {type(frame).__name__}")
        except StatusError as error:
            order.refuse(_wire.refused_result(error, getattr(frame, "id", "")))
            return None
        if isinstance(frame, Events):
            first_events[0] = False
    order.sequence += 1
    message.sequence = order.sequence
    return message


def frames_to_messages(frames: Iterable[Frame], order: _StreamOrder, options: pb.SolveOptions,
                       model: str, stride: int, first_events: List[bool]) -> Iterator[pb.PoseFrame]:
    """The wire frames of `frames`, those refused here queued as answers in `order`; an
    exception of the caller's iterator ends them and is kept in order.failure."""
    try:
        for frame in frames:
            message = frame_proto(frame, order, options, model, stride, first_events)
            if message is not None:
                yield message
    except Exception as error:  # re-raised by stream() after the answers
        order.failure = error


class Client:
    """A channel to a neuroposed daemon. Thread-safe; connects lazily (an unreachable daemon
    shows in the first call as StatusError(UNAVAILABLE))."""

    def __init__(self, address: str, *, token: str = "", client_name: str = "",
                 root_certs: Optional[bytes] = None, cert_chain: Optional[bytes] = None,
                 private_key: Optional[bytes] = None, server_name: str = "",
                 retries: int = 2, timeout_s: float = 60.0):
        options, tls, self._metadata = connection_settings(
            address, token, client_name, root_certs, cert_chain, private_key, server_name,
            retries)
        self._channel = (grpc.secure_channel(address, tls, options) if tls is not None
                         else grpc.insecure_channel(address, options))
        self._stub = pb_grpc.PoseServiceStub(self._channel)
        self._health = self._channel.unary_unary(
            "/grpc.health.v1.Health/Check",
            request_serializer=_wire.HealthCheckRequest.SerializeToString,
            response_deserializer=_wire.HealthCheckResponse.FromString)
        self._timeout_s = timeout_s

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _call(self, method, request):
        try:
            return method(request, timeout=self._timeout_s, metadata=self._metadata)
        except grpc.RpcError as error:
            raise StatusError(error.code(), error.details() or error.code().name) from None

    def solve(self, problem: Union[Problem, pb.SolveRequest], *, backend: str = "",
              network: str = "", priority: int = 0, fallback_to_cpu: bool = False,
              seed: int = 0) -> Result:
        """Solves one problem (SolvePnP); StatusError when it cannot."""
        request = _wire.solve_request(
            problem, _wire.options_proto(backend, network, priority, fallback_to_cpu, seed))
        result = _wire.result_from_proto(self._call(self._stub.SolvePnP, request))
        if not result.ok:
            raise StatusError(result.code, result.message)
        return result

    def stream(self, frames: Iterable[Frame], *, backend: str = "", network: str = "",
               priority: int = 0, fallback_to_cpu: bool = False, seed: int = 0,
               model: str = "", stride: int = 1) -> Iterator[Result]:
        """Streams frames (Problems, or Events chunks for `model`), yielding one answer per
        problem and per event stack, in order. A frame that fails, here or on the daemon,
        is an answer with ok False; the stream goes on. The daemon's window paces `frames`.
        StatusError when the stream itself ends in error."""
        options = _wire.options_proto(backend, network, priority, fallback_to_cpu, seed)
        order = _StreamOrder()
        first_events = [True]

        requests = frames_to_messages(frames, order, options, model, stride, first_events)
        call = self._stub.StreamPoses(requests, timeout=self._timeout_s,
                                      metadata=self._metadata)
        try:
            for message in call:
                result = _wire.result_from_proto(message)
                yield from order.before(result.sequence)
                yield result
        except grpc.RpcError as error:
            raise StatusError(error.code(), error.details() or error.code().name) from None
        finally:
            call.cancel()  # a consumer that stops early ends the call; no-op once finished
        yield from order.before(None)
        if order.failure is not None:
            raise order.failure

    def backends(self) -> pb.ListBackendsResponse:
        """The daemon's pools, and its version in .server.version."""
        return self._call(self._stub.ListBackends, pb.ListBackendsRequest())

    def models(self) -> pb.ListModelsResponse:
        return self._call(self._stub.ListModels, pb.ListModelsRequest())

    def health(self, service: str = "") -> str:
        """grpc.health.v1: "SERVING", "NOT_SERVING", ... of the daemon or of `service`."""
        return _wire.health_status(
            self._call(self._health, _wire.HealthCheckRequest(service=service)))
