"""Recordings from Python: ``MissionRecording`` on made-up events (read back with the
``mcap`` package), and a real mission over a whole stack recorded on both sides at once:
``navigate(record=...)`` here and ``recording_path`` into the planner's recording directory,
whose poses must agree; absolute paths and ``..`` are refused by the planner."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path

import pytest
from mcap.reader import make_reader

import rumbo
from conftest import MAPS, bin_dir, gateway_over_simulator, wait_connected
from rumbo.common.v1 import geometry_pb2, robot_pb2, trajectory_pb2
from rumbo.controller.v1 import controller_pb2
from rumbo.planner.v1 import planner_pb2
from rumbo.server import start_server


def read(path: Path) -> tuple[dict[str, tuple[str, str, str]], list[tuple[str, int, bytes]]]:
    """topic -> (schema name, schema encoding, message encoding), and the messages."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, "a complete file"
        channels = {
            c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].encoding, c.message_encoding)
            for c in summary.channels.values()
        }
        messages = [(ch.topic, m.log_time, m.data) for _, ch, m in reader.iter_messages(log_time_order=False)]
        assert summary.statistics.message_count == len(messages)
    return channels, messages


def event(**kind: object) -> rumbo.MissionEvent:
    return rumbo.MissionEvent.from_proto(planner_pb2.MissionEvent(elapsed=0.0, **kind))  # type: ignore[arg-type]


def following(t: float, x: float) -> rumbo.MissionEvent:
    fb = controller_pb2.FollowFeedback(
        t=t,
        pose=geometry_pb2.Pose2(x=x, y=0.0, theta=math.pi),
        reference=trajectory_pb2.TrajectorySample(x=x, y=0.01, theta=math.pi),
        command=robot_pb2.MotionCommand(
            wheel_speeds=robot_pb2.WheelPair(left=1.0, right=1.1), hold=0.1
        ),
    )
    return event(following=planner_pb2.MissionFollowing(feedback=fb))


def test_a_recording_of_events_has_the_servers_topics_and_robot_times(tmp_path: Path) -> None:
    bench = rumbo.load_bench_map(MAPS / "thesis.json")
    path = planner_pb2.MissionPlanned(
        path=planner_pb2.Path(waypoints=[geometry_pb2.Vec2(x=1.2, y=0.0), geometry_pb2.Vec2(x=-1.0, y=0.0)])
    )
    file = tmp_path / "mission.mcap"
    with rumbo.MissionRecording(file, map=bench.map) as rec:
        rec.write(event(planned=path))
        for k in range(5):
            rec.write(following(10.0 + 0.1 * k, 1.2 - 0.02 * k))
        rec.write(event(planned=path))  # a re-plan, at the latest robot time
        rec.write(event(arrived=planner_pb2.MissionArrived()))
    counts = rec.counts
    channels, messages = read(file)
    assert channels["/robot/pose"] == ("foxglove.PoseInFrame", "jsonschema", "json")
    assert channels["/tf"] == ("foxglove.FrameTransform", "jsonschema", "json")
    assert channels["/reference/pose"] == ("foxglove.PoseInFrame", "jsonschema", "json")
    assert channels["/command"] == ("rumbo.MotionCommand", "jsonschema", "json")
    assert channels["/path"][0] == "foxglove.SceneUpdate"
    assert channels["/obstacles"][0] == "foxglove.SceneUpdate"
    assert counts == {"/obstacles": 1, "/path": 2, "/robot/pose": 5, "/tf": 5, "/reference/pose": 5, "/command": 5}

    by_topic: dict[str, list[tuple[int, dict]]] = {}
    for topic, t, data in messages:
        by_topic.setdefault(topic, []).append((t, json.loads(data)))
    # The map and the first path at the first step's robot time; the re-plan at the last.
    assert [t for t, _ in by_topic["/obstacles"]] == [10_000_000_000]
    assert [t for t, _ in by_topic["/path"]] == [10_000_000_000, 10_400_000_000]
    poses = by_topic["/robot/pose"]
    assert [t for t, _ in poses] == [10_000_000_000 + k * 100_000_000 for k in range(5)]
    first = poses[0][1]
    assert first["frame_id"] == "map" and first["timestamp"] == {"sec": 10, "nsec": 0}
    assert first["pose"]["position"]["x"] == pytest.approx(1.2)
    assert first["pose"]["orientation"]["z"] == pytest.approx(1.0)  # theta = pi
    tf = by_topic["/tf"][0][1]
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("map", "base_link")
    assert by_topic["/command"][0][1] == {"wheel_speeds": {"left": 1.0, "right": 1.1}, "hold": 0.1}
    obstacles = by_topic["/obstacles"][0][1]["entities"]
    assert [e["id"] for e in obstacles] == ["bounds", "obstacle-0", "obstacle-1"]
    assert obstacles[1]["lines"][0]["type"] == 1 and obstacles[1]["triangles"], "a filled loop"
    line = by_topic["/path"][0][1]["entities"][0]["lines"][0]
    assert line["type"] == 0 and [p["x"] for p in line["points"]] == [1.2, -1.0]


def test_a_mission_that_never_moved_still_leaves_a_complete_file(tmp_path: Path) -> None:
    file = tmp_path / "failed.mcap"
    rec = rumbo.MissionRecording(file)
    rec.write(event(failed=planner_pb2.MissionFailed(reason="no path")))
    assert rec.close() == {}
    assert rec.close() == {}, "closing twice is harmless"
    channels, messages = read(file)
    assert channels == {} and messages == []


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[rumbo.Planner, Path]]:
    """A whole stack: a lock-step robot ``mission-1`` at the thesis's start over its own
    simulator and gateway, the pilot, the navigator, and a planner whose recording
    directory is returned."""
    work = tmp_path_factory.mktemp("mission")
    recordings = work / "recordings"
    robots = {"mission-1": ("lockstep", 1.2, 0.0, math.pi)}
    with gateway_over_simulator(work, {}, robots) as gw:
        with rumbo.Gateway(gw.address) as g:
            wait_connected(g)
        (work / "controller.toml").write_text(f'[controller]\ngateway_address = "{gw.address}"\n')
        with start_server("rumbo-controller", ["--config", str(work / "controller.toml")], bin_dir=bin_dir()) as ctl, \
                start_server("rumbo-trajectory", bin_dir=bin_dir()) as traj:  # fmt: skip
            (work / "planner.toml").write_text(
                f'[planner]\ntrajectory_address = "{traj.address}"\ncontroller_address = "{ctl.address}"\n'
                f'gateway_address = "{gw.address}"\nrecording_dir = {json.dumps(str(recordings))}\n'
            )
            with start_server("rumbo-planner", ["--config", str(work / "planner.toml")], bin_dir=bin_dir()) as pl:
                with rumbo.Planner(pl.address, timeout=30.0) as planner:
                    yield planner, recordings


def test_a_mission_recorded_here_and_on_the_planner_agree(stack: tuple[rumbo.Planner, Path], tmp_path: Path) -> None:
    planner, recordings = stack
    bench = rumbo.load_bench_map(MAPS / "thesis.json")
    here = tmp_path / "here.mcap"
    events = list(
        planner.navigate("mission-1", bench.map, (-1.0, 0.0), recording_path="server.mcap", record=here, timeout=120.0)
    )
    assert events[-1].kind == "arrived", events[-1].reason
    steps = sum(1 for e in events if e.kind == "following")

    ours, ours_messages = read(here)
    theirs, theirs_messages = read(recordings / "server.mcap")
    # The same topics and schema names (the servers' foxglove types are protobuf, ours JSON),
    # but for the grown obstacles the events do not carry.
    assert {t: c[0] for t, c in ours.items()} == {t: c[0] for t, c in theirs.items() if t != "/grown_obstacles"}

    def times(messages: list[tuple[str, int, bytes]], topic: str) -> list[int]:
        return [t for top, t, _ in messages if top == topic]

    assert len(times(ours_messages, "/robot/pose")) == steps
    for topic in ("/robot/pose", "/reference/pose", "/command", "/tf"):
        assert times(ours_messages, topic) == times(theirs_messages, topic), topic
    commands = [json.loads(d) for top, _, d in ours_messages if top == "/command"]
    assert all(c["hold"] > 0 for c in commands)


def test_the_planner_keeps_recordings_inside_its_directory(stack: tuple[rumbo.Planner, Path], tmp_path: Path) -> None:
    planner, recordings = stack
    bench = rumbo.load_bench_map(MAPS / "thesis.json")
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    for name in (str(victim), "../../../../../../.." + str(victim), "../x.mcap"):
        with pytest.raises(rumbo.InvalidArgument) as e:
            list(planner.navigate("mission-1", bench.map, (-1.0, 0.0), recording_path=name))
        assert "recording_path" in str(e.value) and json.dumps(name) in str(e.value), str(e.value)
    assert victim.read_text() == "precious"
    assert sorted(p.name for p in recordings.iterdir()) in ([], ["server.mcap"])
