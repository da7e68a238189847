"""The asyncio client: the same calls as neuropose.Client, awaited (grpc.aio)."""
from __future__ import annotations

from typing import AsyncIterable, AsyncIterator, Iterable, Optional, Union

import grpc
import grpc.aio

from neuropose import _wire
from neuropose.client import (Frame, _StreamOrder, connection_settings, frame_proto,
                              frames_to_messages)
from neuropose._wire import Problem, Result, StatusError
from neuropose.v1 import pose_service_pb2 as pb
from neuropose.v1 import pose_service_pb2_grpc as pb_grpc


class AsyncClient:
    """A grpc.aio channel to a neuroposed daemon; use within one event loop."""

    def __init__(self, address: str, *, token: str = "", client_name: str = "",
                 root_certs: Optional[bytes] = None, cert_chain: Optional[bytes] = None,
                 private_key: Optional[bytes] = None, server_name: str = "",
                 retries: int = 2, timeout_s: float = 60.0):
        options, tls, self._metadata = connection_settings(
            address, token, client_name, root_certs, cert_chain, private_key, server_name,
            retries)
        self._channel = (grpc.aio.secure_channel(address, tls, options) if tls is not None
                         else grpc.aio.insecure_channel(address, options))
        self._stub = pb_grpc.PoseServiceStub(self._channel)
        self._health = self._channel.unary_unary(
            "/grpc.health.v1.Health/Check",
            request_serializer=_wire.HealthCheckRequest.SerializeToString,
            response_deserializer=_wire.HealthCheckResponse.FromString)
        self._timeout_s = timeout_s

    async def close(self):
        await self._channel.close()

    async def __aenter__(self):
        return self

    async def __aexit__(self, *exc):
        await self.close()

    async def _call(self, method, request):
        try:
            return await method(request, timeout=self._timeout_s, metadata=self._metadata)
        except grpc.aio.AioRpcError as error:
            raise StatusError(error.code(), error.details() or error.code().name) from None

    async def solve(self, problem: Union[Problem, pb.SolveRequest], *, backend: str = "",
                    network: str = "", priority: int = 0, fallback_to_cpu: bool = False,
                    seed: int = 0) -> Result:
        request = _wire.solve_request(
            problem, _wire.options_proto(backend, network, priority, fallback_to_cpu, seed))
        result = _wire.result_from_proto(await self._call(self._stub.SolvePnP, request))
        if not result.ok:
            raise StatusError(result.code, result.message)
        return result

    async def stream(self, frames: Union[Iterable[Frame], AsyncIterable[Frame]], *,
                     backend: str = "", network: str = "", priority: int = 0,
                     fallback_to_cpu: bool = False, seed: int = 0, model: str = "",
                     stride: int = 1) -> AsyncIterator[Result]:
        """As Client.stream; `frames` may be an async iterable (a camera's queue). A consumer
        that stops early should close the generator (contextlib.aclosing) to end the call."""
        options = _wire.options_proto(backend, network, priority, fallback_to_cpu, seed)
        order = _StreamOrder()
        first_events = [True]

        async def requests():
            try:
                if hasattr(frames, "__aiter__"):
                    async for frame in frames:
                        message = frame_proto(frame, order, options, model, stride, first_events)
                        if message is not None:
                            yield message
                else:  # iterated on the event loop: it must not block
                    for message in frames_to_messages(frames, order, options, model, stride,
                                                      first_events):
                        yield message
            except Exception as error:  # the caller's iterator: re-raised after the answers
                order.failure = error

        call = self._stub.StreamPoses(requests(), timeout=self._timeout_s,
                                      metadata=self._metadata)
        try:
            async for message in call:
                result = _wire.result_from_proto(message)
                for refused in order.before(result.sequence):
                    yield refused
                yield result
        except grpc.aio.AioRpcError as error:
            raise StatusError(error.code(), error.details() or error.code().name) from None
        finally:
            call.cancel()
        for refused in order.before(None):
            yield refused
        if order.failure is not None:
            raise order.failure

    async def backends(self) -> pb.ListBackendsResponse:
        return await self._call(self._stub.ListBackends, pb.ListBackendsRequest())

    async def models(self) -> pb.ListModelsResponse:
        return await self._call(self._stub.ListModels, pb.ListModelsRequest())

    async def health(self, service: str = "") -> str:
        return _wire.health_status(
            await self._call(self._health, _wire.HealthCheckRequest(service=service)))
