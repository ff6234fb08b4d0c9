//! The robots of one gateway, built from the configuration.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;

use rumbo_kit::Shutdown;
use rumbo_math::Pose2;

use crate::arcos::ArcosUnits;
use crate::backend::Backend;
use crate::backend::arcos::ArcosBackend;
use crate::backend::natnet::{NatnetBackend, Receivers};
use crate::backend::simulator::{Channels, SimulatorBackend, SpawnSpec};
use crate::error::GatewayError;
use crate::robot::{Resolution, Robot, RobotSpec};
use crate::settings::{
    BackendSetting, ClockSetting, InputModeSetting, ModelSetting, PoseSourceSetting, RobotSettings,
};
use crate::state::{BackendKind, ClockMode, PoseSource};

/// The robots, by id.
#[derive(Debug, Default)]
pub struct Gateway {
    robots: BTreeMap<String, Arc<Robot>>,
}

impl Gateway {
    /// Builds and starts every configured robot (settings already validated).
    pub fn start(robots: &[RobotSettings], shutdown: &Shutdown) -> Self {
        let mut map = BTreeMap::new();
        let channels = Channels::default();
        let receivers = Receivers::default();
        for settings in robots {
            let (spec, backend) = build(settings, &channels);
            let backend = with_natnet(settings, backend, &receivers);
            let robot = Robot::new(spec);
            robot.start(backend, shutdown.clone());
            map.insert(settings.id.clone(), robot);
        }
        Self { robots: map }
    }

    /// The robot with id `id`; [`GatewayError::RobotNotFound`] when there is none.
    pub fn get(&self, id: &str) -> Result<Arc<Robot>, GatewayError> {
        self.robots
            .get(id)
            .cloned()
            .ok_or_else(|| GatewayError::RobotNotFound(id.to_owned()))
    }

    /// Every robot, ordered by id.
    pub fn robots(&self) -> impl Iterator<Item = &Arc<Robot>> {
        self.robots.values()
    }
}

/// The robot's backend behind its NatNet pose source, when it has one.
fn with_natnet(
    r: &RobotSettings,
    backend: Arc<dyn Backend>,
    receivers: &Receivers,
) -> Arc<dyn Backend> {
    let Some(natnet) = &r.natnet else {
        return backend;
    };
    let spec = natnet
        .spec(&format!("robots[{}].natnet", r.id))
        .expect("validated");
    Arc::new(NatnetBackend {
        inner: backend,
        spec,
        receivers: receivers.clone(),
    })
}

fn build(r: &RobotSettings, channels: &Channels) -> (RobotSpec, Arc<dyn Backend>) {
    let params = r.params.params();
    let spec = RobotSpec {
        id: r.id.clone(),
        backend: match r.backend {
            BackendSetting::Simulator => BackendKind::Simulator,
            BackendSetting::Arcos => BackendKind::Arcos,
        },
        params,
        watchdog: Duration::from_secs_f64(r.watchdog),
        stop_hold: r.stop_hold,
        resolution: match &r.arcos {
            Some(arcos) if r.backend == BackendSetting::Arcos => {
                let units = ArcosUnits::preset(&arcos.units).expect("validated");
                Resolution {
                    // VEL2 in Vel2Divisor (mm/s) steps; VEL in mm/s; RVEL in °/s.
                    wheel_speed: units.vel2_divisor_mm_s * 1e-3 / params.wheel_radius,
                    speed: 1e-3,
                    turn_rate: 1f64.to_radians(),
                }
            }
            _ => Resolution::default(),
        },
    };
    let backend: Arc<dyn Backend> = match r.backend {
        BackendSetting::Simulator => {
            let sim = r.simulator.as_ref().expect("validated");
            let pose_source = match sim.pose_source {
                PoseSourceSetting::Mocap => PoseSource::Mocap,
                PoseSourceSetting::Odometry => PoseSource::Odometry,
                PoseSourceSetting::Truth => PoseSource::Truth,
            };
            Arc::new(SimulatorBackend {
                channels: channels.clone(),
                address: sim.address.clone(),
                tls: sim.tls.clone(),
                robot_id: sim.robot_id.clone().unwrap_or_else(|| r.id.clone()),
                include_truth: sim.include_truth || pose_source == PoseSource::Truth,
                pose_source,
                spawn: sim.spawn.as_ref().map(|s| SpawnSpec {
                    clock: match s.clock {
                        ClockSetting::Lockstep => ClockMode::Lockstep,
                        ClockSetting::Realtime => ClockMode::Realtime,
                    },
                    kinematic: s.model == ModelSetting::Kinematic,
                    torque_input: s.input_mode == InputModeSetting::Torque,
                    initial_pose: Pose2::new(s.x, s.y, s.theta),
                    seed: s.seed,
                }),
                params,
            })
        }
        BackendSetting::Arcos => {
            let arcos = r.arcos.as_ref().expect("validated");
            let units = ArcosUnits::preset(&arcos.units).expect("validated");
            Arc::new(ArcosBackend::new(
                arcos.address.clone(),
                units,
                params.wheel_radius,
                arcos
                    .initial_pose
                    .map(|[x, y, theta]| Pose2::new(x, y, theta)),
            ))
        }
    };
    (spec, backend)
}
