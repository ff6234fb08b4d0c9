"""ControllerService.Step through the real rumbo-controller binary.

Follow is not covered: it needs the gateway and simulator, which are still being
finished (issue #7).
"""

from __future__ import annotations

import math

import pytest

import rumbo
from rumbo.controller.v1 import controller_pb2

# A robot 5 cm to the right of a reference at the origin moving along +x at 0.3 m/s.
ROBOT = rumbo.RobotState("r1", t=1.0, pose=rumbo.Pose(0.0, -0.05, 0.1), v=0.25)
REFERENCE = rumbo.Sample(t=1.0, x=0.0, y=0.0, theta=0.0, v=0.3, omega=0.0,
                         dx=0.3, dy=0.0, ddx=0.0, ddy=0.0, dv=0.0, domega=0.0)  # fmt: skip


@pytest.mark.parametrize(
    ("law", "output", "mode"),
    [
        (None, None, "wheel_torques"),
        ("potential", "wheel_speeds", "wheel_speeds"),
        ("de_luca", None, "wheel_speeds"),
        ("de_luca", "twist", "twist"),
        ("open_loop", "twist", "twist"),
        ("kanayama", "wheel_speeds", "wheel_speeds"),
    ],
)
def test_step_gives_a_finite_command(
    controller: rumbo.Controller, law: str | None, output: str | None, mode: str
) -> None:
    out = controller.step(ROBOT, REFERENCE, dt=0.1, controller=law, output=output)
    assert out.command.mode == mode
    assert out.command.hold == pytest.approx(0.1)
    assert all(math.isfinite(v) for v in out.command.values)
    assert out.state.initialized
    assert out.error.position == pytest.approx(math.hypot(0.0, 0.05), abs=1e-9)


def test_step_carries_state(controller: rumbo.Controller) -> None:
    # De Luca's ξ (2.30) is the law's state: a step starts from the ξ it is given (the
    # reference speed v_r = 0.3 on the first) and holds v = the mean of ξ at the period's
    # start and end (ξ̇ is held over the period, forward Euler). So each step's speed ties
    # the ξ it was given to the ξ it returns.
    first = controller.step(ROBOT, REFERENCE, controller="de_luca", output="twist")
    assert first.state.initialized
    assert first.command.values[0] == pytest.approx((REFERENCE.v + first.state.xi) / 2, abs=1e-12)
    second = controller.step(ROBOT, REFERENCE, controller="de_luca", output="twist", state=first.state)
    assert second.state.initialized
    assert second.command.values[0] == pytest.approx((first.state.xi + second.state.xi) / 2, abs=1e-12)
    # ξ moved (the robot is off the reference), so a step that dropped the state would
    # have started again from v_r: the second step's speed is not the first's.
    assert abs(second.state.xi - first.state.xi) > 1e-3
    assert abs(second.command.values[0] - first.command.values[0]) > 1e-4
    # A state edited by hand is the one used (a ξ the robot can follow: a command cut to
    # its limits also cuts the ξ returned, the law's anti-windup).
    edited = controller_pb2.ControllerState()
    edited.CopyFrom(first.state)
    edited.xi = 0.2
    third = controller.step(ROBOT, REFERENCE, controller="de_luca", output="twist", state=edited)
    assert third.command.values[0] == pytest.approx((0.2 + third.state.xi) / 2, abs=1e-12)
    # The same step with the same state gives the same state.
    again = controller.step(ROBOT, REFERENCE, controller="de_luca", output="twist", state=first.state)
    assert again.state.xi == second.state.xi and again.state.v == second.state.v


def test_open_loop_twist_is_the_reference(controller: rumbo.Controller) -> None:
    out = controller.step(ROBOT, REFERENCE, controller="open_loop", output="twist")
    assert out.command.values == pytest.approx((0.3, 0.0))


def test_step_takes_a_full_spec(controller: rumbo.Controller) -> None:
    spec = controller_pb2.ControllerSpec(
        potential=controller_pb2.PotentialLaw(preset=controller_pb2.POTENTIAL_PRESET_THESIS)
    )
    out = controller.step(ROBOT, REFERENCE, controller=spec, output="twist")
    assert out.command.mode == "twist"


def test_step_invalid_argument_names_the_field(controller: rumbo.Controller) -> None:
    with pytest.raises(rumbo.InvalidArgument) as err:
        controller.step(ROBOT, REFERENCE, dt=0.0)
    assert "dt" in err.value.message
    with pytest.raises(rumbo.InvalidArgument) as err:
        controller.step(ROBOT, REFERENCE, controller="de_luca", output="wheel_torques")
    assert "output" in err.value.message
