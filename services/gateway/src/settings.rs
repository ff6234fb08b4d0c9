//! The gateway's own settings (the `[gateway]` table): `auth` ("tokens" or "off"; no tokens
//! and no `auth` means off with a warning), `[[gateway.tokens]]` (name, role pilot|observer,
//! token | token_env | token_file) and `[[gateway.robots]]` (id, backend simulator|arcos,
//! watchdog in (0, 10] s, stop_hold, AmigoBot `params` overrides, and the backend's table:
//! simulator address, robot_id, pose_source, tls, optional spawn; arcos address, units;
//! optional `natnet`: a motion-capture pose source for either backend, docs/natnet.md).
//! A full annotated example: docs/gateway.md, "Settings".

use rumbo_edge::{FieldError, check};
use rumbo_kit::client::ClientTls;
use rumbo_kit::config::{ConfigError, ServiceConfig};
use serde::{Deserialize, Serialize};

use rumbo_kit::auth::{self, AuthSettings, Role};

/// `[gateway]` settings.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GatewaySettings {
    /// Auth mode; unset: tokens when tokens are configured, off (with a warning) otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub auth: Option<AuthMode>,
    /// Bearer tokens.
    pub tokens: Vec<TokenSettings>,
    /// The robots served.
    pub robots: Vec<RobotSettings>,
}

/// `gateway.auth`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AuthMode {
    /// Every call carries a configured bearer token; its role decides what it may do.
    Tokens,
    /// No authentication: every caller may command every robot.
    Off,
}

/// `[[gateway.tokens]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TokenSettings {
    /// Who holds it (logged; shown as the principal).
    pub name: String,
    /// What the token's holder may do.
    pub role: RoleSetting,
    /// The token itself, written in the settings file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub token: Option<String>,
    /// The name of an environment variable holding the token.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub token_env: Option<String>,
    /// A file holding the token (surrounding whitespace ignored).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub token_file: Option<String>,
}

/// `gateway.tokens[].role`: the [`Role`] a token grants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RoleSetting {
    /// May list robots and stream their state.
    Observer,
    /// May also lease and command robots.
    Pilot,
}

/// `[[gateway.robots]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSettings {
    /// The robot's id at the gateway (1-128 characters of `[A-Za-z0-9._-]`).
    pub id: String,
    /// Which backend drives the robot; its table must be given and the other's not.
    pub backend: BackendSetting,
    /// s: a robot whose commands stop for this long is stopped (real-time clocks).
    #[serde(default = "default_watchdog")]
    pub watchdog: f64,
    /// s: the hold of the zero-speed command that stops the robot (in lock-step its clock
    /// advances by it).
    #[serde(default = "default_stop_hold")]
    pub stop_hold: f64,
    /// The robot's physical parameters: the AmigoBot's, with these overrides.
    #[serde(default)]
    pub params: ParamsSettings,
    /// The simulator backend's table (with `backend = "simulator"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulator: Option<SimulatorSettings>,
    /// The ARCOS backend's table (with `backend = "arcos"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arcos: Option<ArcosSettings>,
    /// A NatNet (OptiTrack Motive) pose source for the robot, whatever its backend.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub natnet: Option<NatnetSettings>,
}

/// `[gateway.robots.natnet]`: the robot's pose from OptiTrack Motive over NatNet, with a
/// fallback to the backend's pose (docs/natnet.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NatnetSettings {
    /// The data channel, `a.b.c.d:port`: a multicast group to join (Motive's default
    /// 239.255.42.99:1511) or a unicast address to bind.
    pub address: String,
    /// The local interface (IPv4 address) on which to join the multicast group, and from
    /// which the command channel sends.
    #[serde(default = "default_natnet_interface")]
    pub interface: String,
    /// The server's command channel, `a.b.c.d:port` (Motive: port 1510): NAT_CONNECT and
    /// server info (the stream's NatNet version), keep-alives, the model description.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub server: Option<String>,
    /// The robot's rigid body (Motive's streaming id).
    pub rigid_body: i32,
    /// Motive's up axis: "y" (its default) or "z".
    #[serde(default = "default_up_axis")]
    pub up_axis: String,
    /// The Motive axis along which the planar x axis runs ("x", "-x", and "z", "-z" with Y
    /// up or "y", "-y" with Z up).
    #[serde(default = "default_x_axis")]
    pub x_axis: String,
    /// Map coordinates (m) of Motive's origin.
    #[serde(default)]
    pub offset: [f64; 2],
    /// Angle (rad) from the map's x axis to the planar x axis, counter-clockwise.
    #[serde(default)]
    pub yaw: f64,
    /// s without a valid frame of the body before the pose falls back to the backend's, in
    /// (0, 10].
    #[serde(default = "default_natnet_timeout")]
    pub timeout: f64,
    /// The stream's NatNet version ("3.0", "3.1", "4.0", "4.1", …) until the server names
    /// it (with `server`).
    #[serde(default = "default_natnet_version")]
    pub version: String,
}

fn default_natnet_interface() -> String {
    "0.0.0.0".into()
}
fn default_up_axis() -> String {
    "y".into()
}
fn default_x_axis() -> String {
    "x".into()
}
fn default_natnet_timeout() -> f64 {
    0.1
}
fn default_natnet_version() -> String {
    "4.1".into()
}

/// What a validated `[gateway.robots.natnet]` table says, parsed.
#[derive(Debug, Clone, PartialEq)]
pub struct NatnetSpec {
    /// The receiver's sockets and version.
    pub receiver: rumbo_natnet::ReceiverConfig,
    /// The robot's rigid body id.
    pub rigid_body: i32,
    /// From Motive's frame to the map.
    pub calibration: rumbo_natnet::Calibration,
    /// Without a valid frame for this long, fall back.
    pub timeout: std::time::Duration,
}

fn ipv4_socket(field: String, text: &str) -> Result<std::net::SocketAddrV4, ConfigError> {
    text.parse().map_err(|_| {
        ConfigError::new(
            field,
            format!("{text:?} is not an IPv4 address and port (a.b.c.d:port)"),
        )
    })
}

impl NatnetSettings {
    /// Checks the table (`field` names it) and parses it.
    pub fn spec(&self, field: &str) -> Result<NatnetSpec, ConfigError> {
        let Self {
            address,
            interface,
            server,
            rigid_body,
            up_axis,
            x_axis,
            offset,
            yaw,
            timeout,
            version,
        } = self;
        let data = ipv4_socket(format!("{field}.address"), address)?;
        if data.port() == 0 {
            return Err(ConfigError::new(
                format!("{field}.address"),
                "needs a port (Motive's data port is 1511)",
            ));
        }
        let interface: std::net::Ipv4Addr = interface.parse().map_err(|_| {
            ConfigError::new(
                format!("{field}.interface"),
                format!("{interface:?} is not an IPv4 address"),
            )
        })?;
        let server = server
            .as_deref()
            .map(|s| ipv4_socket(format!("{field}.server"), s))
            .transpose()?;
        if *rigid_body < 0 {
            return Err(ConfigError::new(
                format!("{field}.rigid_body"),
                format!("{rigid_body}: a streaming id is at least 0"),
            ));
        }
        let up = match up_axis.as_str() {
            "y" | "Y" => rumbo_natnet::UpAxis::Y,
            "z" | "Z" => rumbo_natnet::UpAxis::Z,
            other => {
                return Err(ConfigError::new(
                    format!("{field}.up_axis"),
                    format!("{other:?}: expected \"y\" or \"z\""),
                ));
            }
        };
        let axis = rumbo_natnet::Axis::parse(x_axis).ok_or_else(|| {
            ConfigError::new(
                format!("{field}.x_axis"),
                format!("{x_axis:?}: expected x, -x, y, -y, z or -z"),
            )
        })?;
        for (name, v) in [
            ("offset[0]", offset[0]),
            ("offset[1]", offset[1]),
            ("yaw", *yaw),
        ] {
            check::finite(&format!("{field}.{name}"), v).map_err(setting)?;
        }
        check::positive_at_most(&format!("{field}.timeout"), *timeout, 10.0, "s")
            .map_err(setting)?;
        let version = rumbo_natnet::Version::parse(version)
            .filter(|v| v.is_supported())
            .ok_or_else(|| {
                ConfigError::new(
                    format!("{field}.version"),
                    format!("{version:?}: NatNet 3.x or 4.x"),
                )
            })?;
        let calibration = rumbo_natnet::Calibration {
            up,
            x_axis: axis,
            offset: *offset,
            yaw: *yaw,
        };
        if calibration.validate().is_err() {
            return Err(ConfigError::new(
                format!("{field}.x_axis"),
                format!("{x_axis:?} is Motive's up axis; it must lie in the ground plane"),
            ));
        }
        Ok(NatnetSpec {
            receiver: rumbo_natnet::ReceiverConfig {
                server,
                version,
                ..rumbo_natnet::ReceiverConfig::new(data, interface)
            },
            rigid_body: *rigid_body,
            calibration,
            timeout: std::time::Duration::from_secs_f64(*timeout),
        })
    }
}

fn default_watchdog() -> f64 {
    0.3
}
fn default_stop_hold() -> f64 {
    0.5
}

/// `gateway.robots[].backend`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendSetting {
    /// A robot of a rumbo SimulatorService.
    Simulator,
    /// A robot (or MobileSim/AMRISim) speaking the ARCOS serial protocol over TCP.
    Arcos,
}

/// Overrides of the AmigoBot parameters (docs/design.md, "Robot defaults").
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParamsSettings {
    /// Body mass m (kg), positive.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// Moment of inertia about the vertical axis through the centre of mass (kg·m²),
    /// positive.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inertia: Option<f64>,
    /// Signed offset a from the centre of mass to the axle centre along the body x axis
    /// (m); positive puts the centre of mass behind the axle.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub com_offset: Option<f64>,
    /// Wheel radius r (m), positive.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wheel_radius: Option<f64>,
    /// Half the distance between the wheels, b (m), positive.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub half_track: Option<f64>,
    /// Largest commanded wheel speed (rad/s), positive.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_wheel_speed: Option<f64>,
    /// Largest wheel motor torque (N·m), positive.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_wheel_torque: Option<f64>,
    /// Speed limit of the motion profile (m/s), positive.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_speed: Option<f64>,
    /// Turn-rate limit (rad/s), positive: the pilot never commands more, and a simulated
    /// robot's firmware caps its turn rate there.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_turn_rate: Option<f64>,
    /// Acceleration limit of the motion profile (m/s²), positive.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_acceleration: Option<f64>,
}

impl ParamsSettings {
    /// The AmigoBot with these overrides.
    pub fn params(&self) -> rumbo_robot::RobotParams {
        let mut p = rumbo_robot::RobotParams::amigobot();
        let Self {
            mass,
            inertia,
            com_offset,
            wheel_radius,
            half_track,
            max_wheel_speed,
            max_wheel_torque,
            max_speed,
            max_turn_rate,
            max_acceleration,
        } = self;
        p.max_speed = max_speed.unwrap_or(p.max_speed);
        p.max_turn_rate = max_turn_rate.unwrap_or(p.max_turn_rate);
        p.max_accel = max_acceleration.unwrap_or(p.max_accel);
        p.mass = mass.unwrap_or(p.mass);
        p.inertia = inertia.unwrap_or(p.inertia);
        p.com_offset = com_offset.unwrap_or(p.com_offset);
        p.wheel_radius = wheel_radius.unwrap_or(p.wheel_radius);
        p.half_track = half_track.unwrap_or(p.half_track);
        p.max_wheel_speed = max_wheel_speed.unwrap_or(p.max_wheel_speed);
        p.max_wheel_torque = max_wheel_torque.unwrap_or(p.max_wheel_torque);
        p
    }

    fn validate(&self, field: &str) -> Result<(), ConfigError> {
        let Self {
            mass,
            inertia,
            com_offset,
            wheel_radius,
            half_track,
            max_wheel_speed,
            max_wheel_torque,
            max_speed,
            max_turn_rate,
            max_acceleration,
        } = self;
        let positive = [
            ("mass", mass),
            ("inertia", inertia),
            ("wheel_radius", wheel_radius),
            ("half_track", half_track),
            ("max_wheel_speed", max_wheel_speed),
            ("max_wheel_torque", max_wheel_torque),
            ("max_speed", max_speed),
            ("max_turn_rate", max_turn_rate),
            ("max_acceleration", max_acceleration),
        ];
        for (name, value) in positive {
            if let Some(v) = value {
                check::positive(&format!("{field}.{name}"), *v).map_err(setting)?;
            }
        }
        if let Some(v) = com_offset {
            check::finite(&format!("{field}.com_offset"), *v).map_err(setting)?;
        }
        Ok(())
    }
}

/// `[gateway.robots.simulator]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulatorSettings {
    /// host:port of the SimulatorService.
    pub address: String,
    /// The robot's id in the simulator; default the gateway's id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot_id: Option<String>,
    /// Ask the simulator for its ground truth too (implied by `pose_source = "truth"`).
    #[serde(default)]
    pub include_truth: bool,
    /// Which of the simulator's observations the published state's pose is.
    #[serde(default)]
    pub pose_source: PoseSourceSetting,
    /// Spawn the robot (tolerating ALREADY_EXISTS) on every (re)connect.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spawn: Option<SpawnSettings>,
    /// TLS towards the simulator (empty: plaintext); see rumbo-kit's `ClientTls`. The
    /// robots of one simulator address share one connection, made with the settings of
    /// the first robot that connects.
    #[serde(default, skip_serializing_if = "tls_unset")]
    pub tls: ClientTls,
}

fn tls_unset(tls: &ClientTls) -> bool {
    !tls.is_set()
}

/// `pose_source`: where the published pose comes from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PoseSourceSetting {
    /// Motion capture: noisy, late, sometimes missing (the simulator's default).
    #[default]
    Mocap,
    /// Wheel odometry: dead reckoning, drifts.
    Odometry,
    /// The simulator's ground truth.
    Truth,
}

/// `[gateway.robots.simulator.spawn]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpawnSettings {
    /// How the spawned robot's time advances.
    pub clock: ClockSetting,
    /// Which vehicle model the simulator integrates.
    pub model: ModelSetting,
    /// What the robot's commands set: wheel speeds or wheel torques.
    pub input_mode: InputModeSetting,
    /// Initial position along the map's x axis (m).
    pub x: f64,
    /// Initial position along the map's y axis (m).
    pub y: f64,
    /// Initial heading, counter-clockwise from the map's x axis (rad).
    pub theta: f64,
    /// Seed of the robot's motion-capture noise and dropouts.
    pub seed: u64,
}

/// `spawn.clock`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockSetting {
    /// Time advances only by the hold of each command.
    #[default]
    Lockstep,
    /// Time follows the wall clock.
    Realtime,
}

/// `spawn.model`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelSetting {
    /// The dynamic model (2.15), with the slope terms of (2.13).
    #[default]
    Dynamic,
    /// The kinematic model (2.17): commanded wheel speeds act at once.
    Kinematic,
}

/// `spawn.input_mode`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InputModeSetting {
    /// Commands are wheel speeds (rad/s).
    #[default]
    WheelSpeed,
    /// Commands are wheel torques (N·m).
    Torque,
}

/// `[gateway.robots.arcos]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArcosSettings {
    /// host:port of the robot (or MobileSim/AMRISim, port 8101).
    pub address: String,
    /// Conversion factors: `amigo-sh` (mm, mm/s; the default) or `amigo`.
    #[serde(default = "default_units")]
    pub units: String,
    /// Only `odometry` (the SIP pose) for now.
    #[serde(default = "default_arcos_pose")]
    pub pose_source: PoseSourceSetting,
    /// Where the robot stands in the map when the gateway starts, `[x, y, theta]` (m, m,
    /// rad): its first link's odometry starts there. Unset: at the map's origin, not
    /// placed (`SetPose` places it).
    pub initial_pose: Option<[f64; 3]>,
}

fn default_units() -> String {
    "amigo-sh".into()
}
fn default_arcos_pose() -> PoseSourceSetting {
    PoseSourceSetting::Odometry
}

/// A refused setting (a field check of [`rumbo_edge::check`]) as a configuration error.
fn setting(e: impl Into<FieldError>) -> ConfigError {
    let FieldError { field, message } = e.into();
    ConfigError::new(field, message)
}

/// Checks `address` (the setting `field`): `host:port`.
fn check_address(field: String, address: &str) -> Result<(), ConfigError> {
    let valid = address
        .rsplit_once(':')
        .is_some_and(|(host, port)| !host.is_empty() && port.parse::<u16>().is_ok());
    if valid {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("{address:?} is not host:port"),
        ))
    }
}

/// The table of the backend `name` that robot `field` names (`[gateway.robots.<name>]`),
/// which must be given, while the table of the other backend (`other`, `other_given`)
/// must not.
fn backend_table<'a, T>(
    field: &str,
    name: &str,
    table: Option<&'a T>,
    other: &str,
    other_given: bool,
) -> Result<&'a T, ConfigError> {
    let Some(table) = table else {
        return Err(ConfigError::new(
            format!("{field}.{name}"),
            format!("backend {name:?} needs a [gateway.robots.{name}] table"),
        ));
    };
    if other_given {
        return Err(ConfigError::new(
            format!("{field}.{other}"),
            format!("given for backend {name:?}"),
        ));
    }
    Ok(table)
}

impl GatewaySettings {
    /// The effective auth mode.
    pub fn auth_mode(&self) -> AuthMode {
        self.auth.unwrap_or(if self.tokens.is_empty() {
            AuthMode::Off
        } else {
            AuthMode::Tokens
        })
    }

    /// The `[auth]` table these older `gateway.auth` and `[[gateway.tokens]]` settings
    /// stand for (the gateway's own spelling before every service had `[auth]`).
    pub fn legacy_auth(&self) -> AuthSettings {
        AuthSettings {
            mode: self.auth.map(|m| match m {
                AuthMode::Tokens => auth::AuthMode::Tokens,
                AuthMode::Off => auth::AuthMode::Off,
            }),
            tokens: self
                .tokens
                .iter()
                .map(|t| auth::TokenSettings {
                    name: t.name.clone(),
                    role: match t.role {
                        RoleSetting::Observer => Role::Observer,
                        RoleSetting::Pilot => Role::Pilot,
                    },
                    token: t.token.clone(),
                    token_env: t.token_env.clone(),
                    token_file: t.token_file.clone(),
                    robots: None,
                    acts_for: false,
                })
                .collect(),
            certificates: Vec::new(),
        }
    }

    /// The gateway's authenticator: from `[auth]`, or else from the older `[gateway]`
    /// settings; both at once is an error naming them.
    pub fn authenticator(&self, shared: &AuthSettings) -> Result<auth::Authenticator, ConfigError> {
        let legacy = self.auth.is_some() || !self.tokens.is_empty();
        match (shared.is_set(), legacy) {
            (true, true) => Err(ConfigError::new(
                "gateway.tokens",
                "give the [auth] table or the older gateway.auth / [[gateway.tokens]], not both",
            )),
            (true, false) => shared.authenticator("auth"),
            (false, _) => self.legacy_auth().authenticator("gateway"),
        }
    }
}

impl ServiceConfig for GatewaySettings {
    fn validate(&self) -> Result<(), ConfigError> {
        if self.auth == Some(AuthMode::Tokens) && self.tokens.is_empty() {
            return Err(ConfigError::new(
                "auth",
                "\"tokens\" needs at least one [[gateway.tokens]] entry",
            ));
        }
        for (i, t) in self.tokens.iter().enumerate() {
            if t.name.is_empty() || t.name.len() > 128 {
                return Err(ConfigError::new(
                    format!("tokens[{i}].name"),
                    format!("{:?}: 1-128 characters", t.name),
                ));
            }
            let given = [
                t.token.is_some(),
                t.token_env.is_some(),
                t.token_file.is_some(),
            ];
            if given.iter().filter(|g| **g).count() != 1 {
                return Err(ConfigError::new(
                    format!("tokens[{i}]"),
                    "give exactly one of token, token_env, token_file",
                ));
            }
        }
        let mut seen = std::collections::BTreeSet::new();
        for (i, r) in self.robots.iter().enumerate() {
            let field = format!("robots[{i}]");
            check::id(&format!("{field}.id"), &r.id).map_err(setting)?;
            if !seen.insert(r.id.as_str()) {
                return Err(ConfigError::new(
                    format!("{field}.id"),
                    format!("{:?} is configured twice", r.id),
                ));
            }
            for (name, value) in [("watchdog", r.watchdog), ("stop_hold", r.stop_hold)] {
                check::positive_at_most(&format!("{field}.{name}"), value, 10.0, "s")
                    .map_err(setting)?;
            }
            r.params.validate(&format!("{field}.params"))?;
            if let Some(natnet) = &r.natnet {
                natnet.spec(&format!("{field}.natnet"))?;
            }
            match r.backend {
                BackendSetting::Simulator => {
                    let sim = backend_table(
                        &field,
                        "simulator",
                        r.simulator.as_ref(),
                        "arcos",
                        r.arcos.is_some(),
                    )?;
                    check_address(format!("{field}.simulator.address"), &sim.address)?;
                    rumbo_kit::client::validate_peer(
                        &sim.address,
                        &format!("{field}.simulator.address"),
                        &sim.tls,
                        &format!("{field}.simulator.tls"),
                    )?;
                    if let Some(id) = &sim.robot_id {
                        check::id(&format!("{field}.simulator.robot_id"), id).map_err(setting)?;
                    }
                    if let Some(spawn) = &sim.spawn {
                        for (name, v) in [("x", spawn.x), ("y", spawn.y), ("theta", spawn.theta)] {
                            check::finite(&format!("{field}.simulator.spawn.{name}"), v)
                                .map_err(setting)?;
                        }
                    }
                }
                BackendSetting::Arcos => {
                    let arcos = backend_table(
                        &field,
                        "arcos",
                        r.arcos.as_ref(),
                        "simulator",
                        r.simulator.is_some(),
                    )?;
                    check_address(format!("{field}.arcos.address"), &arcos.address)?;
                    if crate::arcos::ArcosUnits::preset(&arcos.units).is_none() {
                        return Err(ConfigError::new(
                            format!("{field}.arcos.units"),
                            format!("{:?}: expected \"amigo-sh\" or \"amigo\"", arcos.units),
                        ));
                    }
                    if arcos.pose_source != PoseSourceSetting::Odometry {
                        return Err(ConfigError::new(
                            format!("{field}.arcos.pose_source"),
                            "only \"odometry\" is supported for ARCOS robots",
                        ));
                    }
                    for (k, v) in arcos.initial_pose.iter().flatten().enumerate() {
                        check::finite(&format!("{field}.arcos.initial_pose[{k}]"), *v)
                            .map_err(setting)?;
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulator_tls_errors_name_the_field() {
        let ok = parse(
            r#"{"robots": [{"id": "a", "backend": "simulator", "simulator": {"address": "10.0.0.1:50055"}}]}"#,
        )
        .unwrap();
        assert!(!ok.robots[0].simulator.as_ref().unwrap().tls.is_set());
        let cases = [
            (
                r#"{"ca": "/nonexistent/ca.pem"}"#,
                "robots[0].simulator.tls.ca",
            ),
            (r#"{"domain": "sim.lab"}"#, "robots[0].simulator.tls.ca"),
            (
                r#"{"cert": "/nonexistent/c.pem"}"#,
                "robots[0].simulator.tls.ca",
            ),
        ];
        for (tls, field) in cases {
            let text = format!(
                r#"{{"robots": [{{"id": "a", "backend": "simulator", "simulator": {{"address": "10.0.0.1:50055", "tls": {tls}}}}}]}}"#
            );
            assert_eq!(parse(&text).unwrap_err(), field, "{tls}");
        }
    }

    fn parse(text: &str) -> Result<GatewaySettings, String> {
        let s: GatewaySettings = toml_like(text)?;
        s.validate().map_err(|e| e.field)?;
        Ok(s)
    }

    // The kit parses with figment; serde over a TOML-shaped JSON value is enough here.
    fn toml_like(text: &str) -> Result<GatewaySettings, String> {
        serde_json::from_str(text).map_err(|e| e.to_string())
    }

    #[test]
    fn errors_name_the_setting() {
        let sim = r#""simulator": {"address": "127.0.0.1:50055"}"#;
        let cases = [
            (format!(r#"{{"robots": [{{"id": "a", "backend": "simulator", "watchdog": 0, {sim}}}]}}"#), "robots[0].watchdog"),
            (format!(r#"{{"robots": [{{"id": "a b", "backend": "simulator", {sim}}}]}}"#), "robots[0].id"),
            (r#"{"robots": [{"id": "a", "backend": "simulator"}]}"#.to_owned(), "robots[0].simulator"),
            (r#"{"robots": [{"id": "a", "backend": "simulator", "simulator": {"address": "nowhere"}}]}"#.to_owned(), "robots[0].simulator.address"),
            (format!(r#"{{"robots": [{{"id": "a", "backend": "simulator", {sim}}}, {{"id": "a", "backend": "simulator", {sim}}}]}}"#), "robots[1].id"),
            (format!(r#"{{"robots": [{{"id": "a", "backend": "simulator", "params": {{"mass": -1}}, {sim}}}]}}"#), "robots[0].params.mass"),
            (r#"{"robots": [{"id": "a", "backend": "arcos", "arcos": {"address": "h:8101", "units": "x"}}]}"#.to_owned(), "robots[0].arcos.units"),
            (r#"{"auth": "tokens"}"#.to_owned(), "auth"),
            (r#"{"tokens": [{"name": "a", "role": "pilot"}]}"#.to_owned(), "tokens[0]"),
        ];
        for (text, field) in cases {
            assert_eq!(parse(&text).unwrap_err(), field, "{text}");
        }
    }

    #[test]
    fn each_backend_needs_its_own_table_only() {
        let cases = [
            (
                r#"{"robots": [{"id": "a", "backend": "arcos"}]}"#,
                "robots[0].arcos",
            ),
            (
                r#"{"robots": [{"id": "a", "backend": "simulator", "simulator": {"address": "h:1"}, "arcos": {"address": "h:8101"}}]}"#,
                "robots[0].arcos",
            ),
            (
                r#"{"robots": [{"id": "a", "backend": "arcos", "arcos": {"address": "h:8101"}, "simulator": {"address": "h:1"}}]}"#,
                "robots[0].simulator",
            ),
            (
                r#"{"robots": [{"id": "a", "backend": "arcos", "arcos": {"address": "h"}}]}"#,
                "robots[0].arcos.address",
            ),
            (
                r#"{"robots": [{"id": "a", "backend": "simulator", "stop_hold": 11, "simulator": {"address": "h:1"}}]}"#,
                "robots[0].stop_hold",
            ),
            (
                r#"{"robots": [{"id": "a", "backend": "simulator", "simulator": {"address": "h:1", "robot_id": "x y"}}]}"#,
                "robots[0].simulator.robot_id",
            ),
        ];
        for (text, field) in cases {
            assert_eq!(parse(text).unwrap_err(), field, "{text}");
        }
        assert!(
            parse(
                r#"{"robots": [{"id": "a", "backend": "arcos", "arcos": {"address": "h:8101"}}]}"#
            )
            .is_ok()
        );
    }

    #[test]
    fn auth_default_follows_the_tokens() {
        let none = parse("{}").unwrap();
        assert_eq!(none.auth_mode(), AuthMode::Off);
        let shared = AuthSettings::default();
        assert!(none.authenticator(&shared).unwrap().is_off());
        let some = parse(r#"{"tokens": [{"name": "a", "role": "pilot", "token": "0123456789"}]}"#)
            .unwrap();
        assert_eq!(some.auth_mode(), AuthMode::Tokens);
        assert!(!some.authenticator(&shared).unwrap().is_off());
        assert_eq!(some.legacy_auth().tokens[0].role, Role::Pilot);
        let off = parse(
            r#"{"auth": "off", "tokens": [{"name": "a", "role": "pilot", "token": "0123456789"}]}"#,
        )
        .unwrap();
        assert_eq!(off.auth_mode(), AuthMode::Off);
        assert!(off.authenticator(&shared).unwrap().is_off());
        let short =
            parse(r#"{"tokens": [{"name": "a", "role": "pilot", "token": "short"}]}"#).unwrap();
        assert_eq!(
            short.authenticator(&shared).unwrap_err().field,
            "gateway.tokens[0].token"
        );
        // Both spellings at once: refused.
        let both = AuthSettings {
            mode: Some(auth::AuthMode::Off),
            ..AuthSettings::default()
        };
        assert_eq!(
            some.authenticator(&both).unwrap_err().field,
            "gateway.tokens"
        );
    }

    #[test]
    fn natnet_errors_name_the_field() {
        let robot = |natnet: &str| {
            format!(
                r#"{{"robots": [{{"id": "a", "backend": "arcos", "arcos": {{"address": "h:8101"}}, "natnet": {natnet}}}]}}"#
            )
        };
        let ok = parse(&robot(
            r#"{"address": "239.255.42.99:1511", "rigid_body": 3}"#,
        ))
        .unwrap();
        let spec = ok.robots[0].natnet.as_ref().unwrap().spec("n").unwrap();
        assert_eq!(spec.rigid_body, 3);
        assert_eq!(spec.timeout, std::time::Duration::from_millis(100));
        assert_eq!(spec.receiver.version, rumbo_natnet::Version::V4_1);
        assert_eq!(spec.calibration, rumbo_natnet::Calibration::default());
        let cases = [
            (
                r#"{"address": "mocap:1511", "rigid_body": 3}"#,
                "robots[0].natnet.address",
            ),
            (
                r#"{"address": "239.255.42.99:0", "rigid_body": 3}"#,
                "robots[0].natnet.address",
            ),
            (
                r#"{"address": "239.255.42.99:1511", "interface": "lo", "rigid_body": 3}"#,
                "robots[0].natnet.interface",
            ),
            (
                r#"{"address": "239.255.42.99:1511", "server": "h:1510", "rigid_body": 3}"#,
                "robots[0].natnet.server",
            ),
            (
                r#"{"address": "239.255.42.99:1511", "rigid_body": -1}"#,
                "robots[0].natnet.rigid_body",
            ),
            (
                r#"{"address": "239.255.42.99:1511", "rigid_body": 3, "up_axis": "x"}"#,
                "robots[0].natnet.up_axis",
            ),
            (
                r#"{"address": "239.255.42.99:1511", "rigid_body": 3, "x_axis": "y"}"#,
                "robots[0].natnet.x_axis",
            ),
            (
                r#"{"address": "239.255.42.99:1511", "rigid_body": 3, "x_axis": "w"}"#,
                "robots[0].natnet.x_axis",
            ),
            (
                r#"{"address": "239.255.42.99:1511", "rigid_body": 3, "timeout": 0}"#,
                "robots[0].natnet.timeout",
            ),
            (
                r#"{"address": "239.255.42.99:1511", "rigid_body": 3, "timeout": 11}"#,
                "robots[0].natnet.timeout",
            ),
            (
                r#"{"address": "239.255.42.99:1511", "rigid_body": 3, "version": "2.9"}"#,
                "robots[0].natnet.version",
            ),
            (
                r#"{"address": "239.255.42.99:1511", "rigid_body": 3, "version": "four"}"#,
                "robots[0].natnet.version",
            ),
        ];
        for (natnet, field) in cases {
            assert_eq!(parse(&robot(natnet)).unwrap_err(), field, "{natnet}");
        }
        // Z up: the map's x axis may be Motive's y axis, not its z axis.
        assert!(
            parse(&robot(
                r#"{"address": "127.0.0.1:1511", "rigid_body": 1, "up_axis": "z", "x_axis": "-y"}"#
            ))
            .is_ok()
        );
        assert_eq!(
            parse(&robot(
                r#"{"address": "127.0.0.1:1511", "rigid_body": 1, "up_axis": "z", "x_axis": "z"}"#
            ))
            .unwrap_err(),
            "robots[0].natnet.x_axis"
        );
    }

    #[test]
    fn defaults() {
        let s = parse(r#"{"robots": [{"id": "a", "backend": "simulator", "simulator": {"address": "localhost:50055"}}]}"#).unwrap();
        let r = &s.robots[0];
        assert_eq!(r.watchdog, 0.3);
        assert_eq!(
            r.simulator.as_ref().unwrap().pose_source,
            PoseSourceSetting::Mocap
        );
        assert_eq!(r.params.params(), rumbo_robot::RobotParams::amigobot());
    }
}
