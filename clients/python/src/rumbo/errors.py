"""Errors of rumbo's services, one class per gRPC status code.

Every failed call raises a :class:`RumboError` subclass chosen by the status code, with
the server's message (which names the offending field and value; docs/design.md,
"Contract decisions")::

    try:
        planner.plan(m, start=(9, 9), goal=(0, 0))
    except rumbo.InvalidArgument as e:
        print(e.code, e.message)   # StatusCode.INVALID_ARGUMENT, "start: ... outside ..."
"""

from __future__ import annotations

from typing import Any

import grpc

__all__ = [
    "RumboError",
    "Cancelled",
    "Unknown",
    "InvalidArgument",
    "DeadlineExceeded",
    "NotFound",
    "AlreadyExists",
    "PermissionDenied",
    "ResourceExhausted",
    "FailedPrecondition",
    "Aborted",
    "OutOfRange",
    "Unimplemented",
    "Internal",
    "Unavailable",
    "DataLoss",
    "Unauthenticated",
    "from_rpc_error",
    "from_status",
]


class RumboError(Exception):
    """A call to a rumbo service failed.

    Attributes:
        code: the gRPC status code.
        message: the server's message (for INVALID_ARGUMENT it names the field).
        details: the status's binary details, if any.
    """

    code: grpc.StatusCode = grpc.StatusCode.UNKNOWN

    def __init__(self, message: str, code: grpc.StatusCode | None = None, details: Any = None):
        super().__init__(message)
        if code is not None:
            self.code = code
        self.message = message
        self.details = details

    def __str__(self) -> str:
        return f"{self.code.name}: {self.message}"


def _subclass(name: str, code: grpc.StatusCode, doc: str) -> type[RumboError]:
    return type(name, (RumboError,), {"code": code, "__doc__": doc})


Cancelled = _subclass("Cancelled", grpc.StatusCode.CANCELLED, "The call was cancelled.")
Unknown = _subclass("Unknown", grpc.StatusCode.UNKNOWN, "An unknown error.")
InvalidArgument = _subclass(
    "InvalidArgument", grpc.StatusCode.INVALID_ARGUMENT, "Malformed input; the message names the field."
)
DeadlineExceeded = _subclass(
    "DeadlineExceeded", grpc.StatusCode.DEADLINE_EXCEEDED, "The call's deadline (timeout=) passed."
)
NotFound = _subclass("NotFound", grpc.StatusCode.NOT_FOUND, "An unknown map or robot.")
AlreadyExists = _subclass("AlreadyExists", grpc.StatusCode.ALREADY_EXISTS, "Already exists.")
PermissionDenied = _subclass(
    "PermissionDenied", grpc.StatusCode.PERMISSION_DENIED, "The token's role may not do this."
)
ResourceExhausted = _subclass(
    "ResourceExhausted", grpc.StatusCode.RESOURCE_EXHAUSTED, "The server shed load."
)
FailedPrecondition = _subclass(
    "FailedPrecondition",
    grpc.StatusCode.FAILED_PRECONDITION,
    "Wrong state, e.g. a robot leased by another pilot.",
)
Aborted = _subclass("Aborted", grpc.StatusCode.ABORTED, "Aborted.")
OutOfRange = _subclass("OutOfRange", grpc.StatusCode.OUT_OF_RANGE, "Out of range.")
Unimplemented = _subclass(
    "Unimplemented", grpc.StatusCode.UNIMPLEMENTED, "The server does not offer this RPC (yet)."
)
Internal = _subclass("Internal", grpc.StatusCode.INTERNAL, "A broken invariant on the server.")
Unavailable = _subclass(
    "Unavailable", grpc.StatusCode.UNAVAILABLE, "The server or a robot link is unreachable."
)
DataLoss = _subclass("DataLoss", grpc.StatusCode.DATA_LOSS, "Data loss.")
Unauthenticated = _subclass(
    "Unauthenticated", grpc.StatusCode.UNAUTHENTICATED, "No valid token was sent."
)

_BY_CODE: dict[grpc.StatusCode, type[RumboError]] = {
    cls.code: cls
    for cls in (
        Cancelled,
        Unknown,
        InvalidArgument,
        DeadlineExceeded,
        NotFound,
        AlreadyExists,
        PermissionDenied,
        ResourceExhausted,
        FailedPrecondition,
        Aborted,
        OutOfRange,
        Unimplemented,
        Internal,
        Unavailable,
        DataLoss,
        Unauthenticated,
    )
}


def from_rpc_error(err: grpc.RpcError) -> RumboError:
    """Converts a grpc.RpcError (a failed call) into the matching RumboError subclass."""
    code_fn = getattr(err, "code", None)
    code = code_fn() if callable(code_fn) else grpc.StatusCode.UNKNOWN
    details_fn = getattr(err, "details", None)
    message = (details_fn() if callable(details_fn) else None) or str(err)
    trailing = getattr(err, "trailing_metadata", None)
    extra = trailing() if callable(trailing) else None
    cls = _BY_CODE.get(code, RumboError)
    return cls(message, code=code, details=extra)


_BY_NUMBER: dict[int, grpc.StatusCode] = {c.value[0]: c for c in grpc.StatusCode}


def from_status(code: int, message: str) -> RumboError:
    """The RumboError subclass of a numeric status code (``google.rpc.Code``, as in a
    ``FleetError``) with ``message``; an unknown number gives a plain RumboError with
    code UNKNOWN."""
    status = _BY_NUMBER.get(code, grpc.StatusCode.UNKNOWN)
    cls = _BY_CODE.get(status, RumboError)
    return cls(message, code=status)
