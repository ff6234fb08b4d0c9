"""rumbo: a typed Python client of rumbo's gRPC services.

The clients (each takes ``"host:port"`` or a ``grpc.Channel``, a default ``timeout=``,
and is a context manager):

- :class:`Planner` -- maps, :meth:`Planner.plan`, :meth:`Planner.navigate`
- :class:`Trajectory` -- :meth:`Trajectory.generate`, :meth:`Trajectory.reference`
- :class:`Controller` -- :meth:`Controller.step`, :meth:`Controller.follow`
- :class:`Gateway` -- :meth:`Gateway.list_robots`, :meth:`Gateway.stream_state`,
  leases (:meth:`Gateway.acquire_lease`), :meth:`Gateway.control` (a
  :class:`ControlSession`), :meth:`Gateway.control_fleet` (a :class:`FleetSession`),
  :meth:`Gateway.stop`
- :class:`Simulator` -- :meth:`Simulator.spawn_robot`, :meth:`Simulator.list_robots`,
  :meth:`Simulator.reset`, :meth:`Simulator.delete_robot`, :meth:`Simulator.connect`
  (a :class:`LockstepSession`)

:meth:`Planner.navigate` takes ``record="mission.mcap"`` to write the mission's MCAP
recording on this machine from its events (:class:`MissionRecording`, with the ``record``
extra).

Failed calls raise a :class:`RumboError` subclass named after the gRPC status code
(:class:`InvalidArgument`, :class:`NotFound`, ...). The generated protobuf modules are
importable as ``rumbo.<service>.v1.<file>_pb2`` (e.g. ``from rumbo.common.v1 import
geometry_pb2``) for anything the wrapper does not cover.
"""

from rumbo._controller import (
    Controller,
    FollowFeedback,
    FollowResult,
    StepResult,
    TrackingError,
    controller_spec,
)
from rumbo._gateway import (
    ControlSession,
    FleetSession,
    FleetUpdate,
    Gateway,
    Health,
    Lease,
    RobotInfo,
    StateUpdate,
)
from rumbo._planner import Graph, MapInfo, MissionEvent, Planner, PlanResult, PlanStats
from rumbo._simulator import (
    AMIGOBOT,
    LockstepSession,
    PoseNoise,
    SimRobotInfo,
    SimStep,
    Simulator,
    Slope,
)
from rumbo._trajectory import Limits, Trajectory
from rumbo.errors import *  # noqa: F403
from rumbo.errors import RumboError, from_rpc_error, from_status
from rumbo.maps import BenchMap, load_bench_map
from rumbo.recording import MissionRecording
from rumbo.server import Server, start_server
from rumbo.types import (
    Circle,
    Command,
    Epicycle,
    Footprint,
    Line,
    Map,
    Obstacle,
    Point,
    Pose,
    RobotState,
    Sample,
    Segment,
    TrajectoryResult,
    TrajectorySummary,
)
from rumbo import errors as _errors

__version__ = "0.1.0"

__all__ = [
    "Planner", "PlanResult", "PlanStats", "Graph", "MapInfo", "MissionEvent",
    "Trajectory", "TrajectoryResult", "TrajectorySummary", "Limits", "Sample", "Segment",
    "Epicycle", "Circle", "Line",
    "Controller", "StepResult", "FollowFeedback", "FollowResult", "TrackingError",
    "controller_spec",
    "Gateway", "RobotInfo", "StateUpdate", "Health", "Lease", "ControlSession",
    "FleetSession", "FleetUpdate",
    "Simulator", "SimRobotInfo", "PoseNoise", "Slope", "LockstepSession", "SimStep",
    "AMIGOBOT",
    "Map", "Obstacle", "Footprint", "Point", "Pose", "RobotState", "Command",
    "BenchMap", "load_bench_map", "Server", "start_server", "MissionRecording",
    "RumboError", "from_rpc_error", *_errors.__all__,
]  # fmt: skip
