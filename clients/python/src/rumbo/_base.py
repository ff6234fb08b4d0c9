"""What every client shares: the channel, deadlines, metadata and error mapping."""

from __future__ import annotations

import queue
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Generic, Optional, TypeVar

import grpc
from grpc_health.v1 import health_pb2, health_pb2_grpc

from rumbo.errors import DeadlineExceeded, RumboError, from_rpc_error

T = TypeVar("T")
Metadata = Sequence[tuple[str, str]]


def call(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """Calls a unary stub method, turning a grpc.RpcError into a RumboError."""
    try:
        return fn(*args, **kwargs)
    except grpc.RpcError as e:
        raise from_rpc_error(e) from None


def stream(responses: Iterator[T]) -> Iterator[T]:
    """Iterates a server stream, turning a grpc.RpcError into a RumboError. Closing the
    generator (``break`` out of the loop, ``.close()``) cancels the call."""
    try:
        for r in responses:
            yield r
    except grpc.RpcError as e:
        raise from_rpc_error(e) from None
    finally:
        cancel = getattr(responses, "cancel", None)
        if callable(cancel):
            cancel()


class Requests(Generic[T]):
    """The request side of a client-streaming call, fed from any thread: give the object
    itself to the stub as the request iterator, :meth:`put` each message, and
    :meth:`end` to half-close."""

    _END = object()

    def __init__(self) -> None:
        self._queue: "queue.Queue[object]" = queue.Queue()

    def put(self, message: T) -> None:
        self._queue.put(message)

    def end(self) -> None:
        self._queue.put(self._END)

    def __iter__(self) -> Iterator[T]:
        while True:
            message = self._queue.get()
            if message is self._END:
                return
            yield message  # type: ignore[misc]


class Client:
    """Base of the service clients: owns (or borrows) a channel to ``address``.

    Args:
        address: ``host:port`` of the server (no scheme), or an existing ``grpc.Channel``.
        timeout: the default deadline (s) of each call; ``None`` means no deadline. Each
            method also takes ``timeout=``.
        metadata: extra metadata sent with every call.

    Usable as a context manager; :meth:`close` closes a channel it opened.
    """

    def __init__(
        self,
        address: "str | grpc.Channel",
        *,
        timeout: Optional[float] = 30.0,
        metadata: Optional[Metadata] = None,
    ) -> None:
        if isinstance(address, grpc.Channel):
            self._channel = address
            self._owns_channel = False
            self.address = ""
        else:
            self.address = address
            self._channel = grpc.insecure_channel(address)
            self._owns_channel = True
        self.timeout = timeout
        self._metadata: list[tuple[str, str]] = list(metadata or [])

    @property
    def channel(self) -> grpc.Channel:
        return self._channel

    def _opts(self, timeout: Optional[float]) -> dict[str, Any]:
        return {
            "timeout": self.timeout if timeout is None else timeout,
            "metadata": self._metadata or None,
        }

    def wait_ready(self, timeout: float = 10.0, service: str = "") -> None:
        """Polls ``grpc.health.v1.Health/Check`` until it answers SERVING for ``service``
        (``""``: the whole server); raises DeadlineExceeded after ``timeout`` seconds."""
        wait_serving(self._channel, timeout=timeout, service=service)

    def close(self) -> None:
        if self._owns_channel:
            self._channel.close()

    def __enter__(self: T) -> T:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def wait_serving(channel: grpc.Channel, timeout: float = 10.0, service: str = "") -> None:
    """Polls the health service of ``channel`` until SERVING or ``timeout`` (s) passes."""
    stub = health_pb2_grpc.HealthStub(channel)
    deadline = time.monotonic() + timeout
    last: str = "no answer"
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            raise DeadlineExceeded(f"health of {service or 'the server'!r} not SERVING after {timeout} s: {last}")
        try:
            reply = stub.Check(
                health_pb2.HealthCheckRequest(service=service), timeout=min(left, 1.0), wait_for_ready=True
            )
            if reply.status == health_pb2.HealthCheckResponse.SERVING:
                return
            last = health_pb2.HealthCheckResponse.ServingStatus.Name(reply.status)
        except grpc.RpcError as e:
            last = str(from_rpc_error(e))
        time.sleep(min(0.05, max(0.0, deadline - time.monotonic())))


def enum_name(enum: Any, value: int, prefix: str) -> str:
    """``PLAN_OUTCOME_FOUND`` -> ``FOUND``."""
    name: str = enum.Name(value)
    return name[len(prefix):] if name.startswith(prefix) else name


def enum_value(enum: Any, name: "str | int", prefix: str, what: str) -> Any:
    """``"a_star"`` -> ``ALGORITHM_A_STAR``'s number; ints pass through."""
    if isinstance(name, int):
        return name
    key = prefix + name.upper().replace("-", "_")
    try:
        return int(enum.Value(key))
    except ValueError:
        names = [n[len(prefix):].lower() for n in enum.keys() if not n.endswith("UNSPECIFIED")]
        raise ValueError(f"{what}: unknown {name!r}; one of {names}") from None


__all__ = ["Client", "call", "stream", "wait_serving", "RumboError"]
