//! The closed loop's processes for contract and end-to-end tests: a simulator with robots
//! spawned directly (so that their noise, clock and pose are the test's), a gateway
//! serving them with bearer tokens, and a controller pointed at the gateway. Included as
//! a module (`#[path = "e2e_stack.rs"] mod stack;`) by the tests that need it.

#![allow(dead_code)]

use std::time::Duration;

use rumbo_contract_tests::*;
use rumbo_proto::common::v1 as common;
use rumbo_proto::controller::v1 as ctl;
use rumbo_proto::gateway::v1 as gw;
use rumbo_proto::simulator::v1 as sim;
use tonic::Request;
use tonic::transport::Channel;

/// The pilots' bearer token at the gateway.
pub(crate) const PILOT_TOKEN: &str = "pilot-token-0123";

pub(crate) type Controller = ctl::controller_service_client::ControllerServiceClient<Channel>;
pub(crate) type Gateway = gw::robot_gateway_service_client::RobotGatewayServiceClient<Channel>;
pub(crate) type Simulator = sim::simulator_service_client::SimulatorServiceClient<Channel>;

/// A request with the pilot token.
pub(crate) fn authed<T>(message: T) -> Request<T> {
    let mut request = Request::new(message);
    request.metadata_mut().insert(
        "authorization",
        format!("Bearer {PILOT_TOKEN}").parse().unwrap(),
    );
    request
}

/// The three processes.
pub(crate) struct Stack {
    pub simulator: Server,
    pub gateway: Option<Server>,
    pub controller: Server,
}

/// Extra settings of a stack start.
#[derive(Debug, Clone, Default)]
pub(crate) struct StackOptions {
    /// Extra `[server]` lines of the gateway and the controller (e.g. concurrency).
    pub server_toml: String,
    /// Extra `[server]` lines of the controller alone (e.g. `realtime_priority`).
    pub controller_server_toml: String,
    /// Extra `[controller]` lines.
    pub controller_toml: String,
    /// Extra environment of the simulator.
    pub simulator_env: Vec<(String, String)>,
    /// The `[auth]` table of the gateway and the controller; unset, auth off.
    pub auth_toml: Option<String>,
}

impl Stack {
    /// Starts a simulator, spawns `robots` in it, starts a gateway serving them (pose
    /// from motion capture) and a controller; waits until every robot's link is up.
    pub(crate) async fn start(robots: &[sim::SpawnRobotRequest]) -> Stack {
        Self::start_with(robots, StackOptions::default()).await
    }

    pub(crate) async fn start_with(
        robots: &[sim::SpawnRobotRequest],
        options: StackOptions,
    ) -> Stack {
        let simulator = Server::start_with(
            "rumbo-simulator",
            StartOptions {
                env: options.simulator_env.clone(),
                config_toml: Some(format!("[server]\n{}\n", options.server_toml)),
                ..Default::default()
            },
        )
        .await;
        let mut s = Simulator::new(simulator.channel());
        for r in robots {
            s.spawn_robot(r.clone()).await.expect("spawn robot");
        }
        // One person's stack on loopback: auth off (tests/security.rs has a stack with it
        // on); the requests still carry the pilot token, which nobody checks.
        let auth = options
            .auth_toml
            .clone()
            .unwrap_or_else(|| "[auth]\nmode = \"off\"\n".into());
        let mut config = format!("[server]\n{}\n{auth}[gateway]\n", options.server_toml);
        for r in robots {
            config.push_str(&format!(
                "[[gateway.robots]]\nid = \"{id}\"\nbackend = \"simulator\"\nwatchdog = 0.3\n\
                 [gateway.robots.simulator]\naddress = \"{addr}\"\npose_source = \"mocap\"\n",
                id = r.robot_id,
                addr = simulator.address()
            ));
        }
        let gateway = Server::start_with(
            "rumbo-gateway",
            StartOptions {
                config_toml: Some(config),
                ..Default::default()
            },
        )
        .await;
        let controller = Server::start_with(
            "rumbo-controller",
            StartOptions {
                config_toml: Some(format!(
                    "[server]\n{}\n{}\n{auth}[controller]\ngateway_address = \"{}\"\n{}\n",
                    options.server_toml,
                    options.controller_server_toml,
                    gateway.address(),
                    options.controller_toml
                )),
                ..Default::default()
            },
        )
        .await;
        let stack = Stack {
            simulator,
            gateway: Some(gateway),
            controller,
        };
        stack.wait_connected(robots.len()).await;
        stack
    }

    pub(crate) fn controller(&self) -> Controller {
        Controller::new(self.controller.channel())
    }

    pub(crate) fn gateway(&self) -> Gateway {
        Gateway::new(self.gateway.as_ref().expect("the gateway runs").channel())
    }

    pub(crate) fn simulator(&self) -> Simulator {
        Simulator::new(self.simulator.channel())
    }

    /// Polls ListRobots until `n` robots are CONNECTED (20 s at most).
    pub(crate) async fn wait_connected(&self, n: usize) {
        let mut g = self.gateway();
        let deadline = tokio::time::Instant::now() + Duration::from_secs(20);
        loop {
            let robots = g
                .list_robots(authed(gw::ListRobotsRequest::default()))
                .await
                .expect("ListRobots")
                .into_inner()
                .robots;
            let up = robots
                .iter()
                .filter(|r| r.link() == gw::LinkStatus::Connected)
                .count();
            if up >= n {
                return;
            }
            assert!(
                tokio::time::Instant::now() < deadline,
                "only {up} of {n} robots connected; gateway stderr:\n{}",
                self.gateway.as_ref().unwrap().stderr()
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// The simulator's ground truth of a robot.
    pub(crate) async fn truth(&self, robot_id: &str) -> common::RobotState {
        self.simulator()
            .list_robots(sim::ListRobotsRequest::default())
            .await
            .expect("simulator ListRobots")
            .into_inner()
            .robots
            .into_iter()
            .find(|r| r.robot_id == robot_id)
            .and_then(|r| r.truth)
            .expect("the robot's truth")
    }
}

/// A spawn request: AmigoBot, dynamic model, wheel-speed input, at `pose`.
pub(crate) fn robot(id: &str, clock: sim::Clock, pose: (f64, f64, f64)) -> sim::SpawnRobotRequest {
    sim::SpawnRobotRequest {
        robot_id: id.into(),
        initial_pose: Some(common::Pose2 {
            x: pose.0,
            y: pose.1,
            theta: pose.2,
        }),
        model: sim::Model::Dynamic as i32,
        input_mode: sim::InputMode::WheelSpeed as i32,
        clock: clock as i32,
        ..Default::default()
    }
}

/// An analytic trajectory: a straight line from the origin along +x.
pub(crate) fn line(speed: f64, duration: f64) -> common::Trajectory {
    common::Trajectory {
        summary: Some(common::TrajectorySummary {
            duration,
            ..Default::default()
        }),
        curve: Some(common::ReferenceCurve {
            curve: Some(common::reference_curve::Curve::Line(common::Line {
                start: None,
                heading: 0.0,
                speed,
            })),
        }),
        ..Default::default()
    }
}

/// The epicycle (4.1)-(4.2) as an analytic trajectory.
pub(crate) fn epicycle(e: common::Epicycle, duration: f64) -> common::Trajectory {
    common::Trajectory {
        summary: Some(common::TrajectorySummary {
            duration,
            ..Default::default()
        }),
        curve: Some(common::ReferenceCurve {
            curve: Some(common::reference_curve::Curve::Epicycle(e)),
        }),
        ..Default::default()
    }
}

/// Reads a Follow stream to its end: the feedback count and the result.
pub(crate) async fn finish(
    stream: &mut tonic::Streaming<ctl::FollowResponse>,
) -> (usize, ctl::FollowResult) {
    let mut n = 0;
    loop {
        let message = tokio::time::timeout(Duration::from_secs(120), stream.message())
            .await
            .expect("the Follow stream stalled")
            .expect("the Follow stream failed")
            .expect("the Follow stream ended without a result");
        if message.feedback.is_some() {
            n += 1;
        }
        if let Some(result) = message.result {
            return (n, result);
        }
    }
}
