//! The thesis's experiments as data (`scenarios/*.toml`, docs/design.md, "The thesis's
//! experiments"). The thesis does not give the curve's constants, the triangles or the robot's
//! parameters; these files fix them, and every report prints them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The epicycle (4.1)-(4.2) of E1 and E2.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpicycleSpec {
    /// Radius of the first rotating term (m).
    pub a1: f64,
    /// Radius of the second rotating term (m).
    pub a2: f64,
    /// Angular rate of the first term (rad/s).
    pub w1: f64,
    /// Angular rate of the second term (rad/s).
    pub w2: f64,
    /// Phase of the first term at t = 0 (rad).
    pub phi1: f64,
    /// Phase of the second term at t = 0 (rad).
    pub phi2: f64,
    /// Centre (m, map frame).
    pub center: [f64; 2],
    /// Length of the run (s).
    pub duration: f64,
}

/// The reference curve of E1 and E2 (`[curve]`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurveSpec {
    /// The epicycle (`[curve.epicycle]`).
    pub epicycle: EpicycleSpec,
}

/// The robot (the AmigoBot of docs/design.md, "Robot defaults").
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Mass (kg).
    pub mass: f64,
    /// Moment of inertia about the centre of mass (kg·m²).
    pub inertia: f64,
    /// Distance from the wheel axle to the centre of mass (m).
    pub com_offset: f64,
    /// Wheel radius (m).
    pub wheel_radius: f64,
    /// Half the distance between the wheels (m).
    pub half_track: f64,
    /// The simulator's model: `kinematic` or `dynamic` (2.15).
    pub model: String,
    /// What the robot takes: `wheel_speed` or `torque`.
    pub input_mode: String,
    /// The turn-rate cap of the robot's firmware and the pilot (rad/s); none: the
    /// AmigoBot's 0.87.
    #[serde(default)]
    pub max_turn_rate: Option<f64>,
}

/// Motion capture.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    /// Standard deviation of the measured position (m).
    pub position_stddev: f64,
    /// Standard deviation of the measured heading (rad).
    pub heading_stddev: f64,
    /// Delay from a pose to its measurement (s).
    pub latency: f64,
    /// Probability that a measurement is lost.
    pub dropout_probability: f64,
    /// Measurement rate (Hz).
    pub rate_hz: f64,
    /// Resolution the positions are rounded to (m).
    pub resolution: f64,
    /// Seed of the noise.
    pub seed: u64,
}

/// The pilot loop.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopSpec {
    /// Rate of the pilot loop (Hz).
    pub rate_hz: f64,
    /// Time after which the metrics count (s): the steady state.
    pub steady_after: f64,
    /// How time runs (`lockstep`: the simulator steps with the pilot).
    pub clock: String,
    /// Distance to the goal at which the run counts as arrived (m); unset, the service's default.
    pub goal_tolerance: Option<f64>,
    /// Position error at which the pilot aborts (m); unset, the service's default (with a
    /// map: what the reference's clearance allows).
    #[serde(default)]
    pub max_position_error: Option<f64>,
}

/// A pilot: a law and its options, as the scenario spells them.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerChoice {
    /// The law: `de_luca`, `potential`, `kanayama` or `open_loop`.
    pub law: String,
    /// The potential law's preset, `rumbo` or `thesis`; unset, `rumbo`.
    pub preset: Option<String>,
    /// What the pilot commands: `wheel_speeds`, `wheel_torques` or `twist`.
    pub output: Option<String>,
    /// Whether each pose is predicted forward over the capture's latency; unset, the default (on).
    pub latency_compensation: Option<bool>,
    /// De Luca's gain k1 (table 2.2); unset, the service's default.
    pub k1: Option<f64>,
    /// De Luca's gain k2 (table 2.2); unset, the service's default.
    pub k2: Option<f64>,
    /// De Luca's gain k3 (table 2.2); unset, the service's default.
    pub k3: Option<f64>,
    /// De Luca's gain k4 (table 2.2); unset, the service's default.
    pub k4: Option<f64>,
}

/// Where E1/E2 start: `offset` m to the right of the curve's start, facing along it.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffsetStart {
    /// Distance to the right of the curve's start (m).
    pub offset: f64,
}

/// E1 or E2: tracking the epicycle.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackingScenario {
    /// The experiment's id (`E1`, `E2`).
    pub id: String,
    /// Its title.
    pub title: String,
    /// The reference curve.
    pub curve: CurveSpec,
    /// The robot.
    pub robot: RobotSpec,
    /// Where it starts.
    pub start: OffsetStart,
    /// The motion capture's noise.
    pub noise: NoiseSpec,
    /// The pilot loop (`[loop]`).
    #[serde(rename = "loop")]
    pub loop_: LoopSpec,
    /// The pilots to run, by settings name (`rumbo`, `thesis`).
    pub controllers: BTreeMap<String, ControllerChoice>,
    /// The thesis's figures, by metric name.
    pub thesis: BTreeMap<String, f64>,
    /// The bounds a run must meet, by `<metric>_below` name.
    pub expect: BTreeMap<String, f64>,
}

/// E3's start pose.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseStart {
    /// x (m, map frame).
    pub x: f64,
    /// y (m, map frame).
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
}

/// E3's planning footprint.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FootprintSpec {
    /// Half the side of the square footprint (m).
    pub square_half_side: f64,
    /// Safety margin added around it (m).
    pub margin: f64,
    /// Room the mission's path keeps from the grown obstacles (m); unset, the planner's
    /// default (`NavigateRequest.clearance`).
    #[serde(default)]
    pub clearance: Option<f64>,
}

/// E3's trajectory limits.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsSpec {
    /// Speed limit (m/s).
    pub max_speed: f64,
    /// Acceleration limit (m/s²).
    pub max_acceleration: f64,
    /// Turn-rate limit (rad/s).
    pub max_turn_rate: f64,
    /// Wheel-speed limit (rad/s).
    pub max_wheel_speed: f64,
    /// Wheel radius for the wheel-speed limit (m).
    pub wheel_radius: f64,
    /// Half track for the wheel-speed limit (m).
    pub half_track: f64,
}

/// E3: the full mission.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionScenario {
    /// The experiment's id (`E3`).
    pub id: String,
    /// Its title.
    pub title: String,
    /// The map file, relative to the scenario's folder (benchmark JSON format).
    pub map: String,
    /// The goal (m, map frame).
    pub goal: [f64; 2],
    /// The planner's search algorithm, e.g. `dijkstra`.
    pub algorithm: String,
    /// Where the robot starts.
    pub start: PoseStart,
    /// The footprint the plan keeps clear.
    pub footprint: FootprintSpec,
    /// The trajectory's limits.
    pub limits: LimitsSpec,
    /// The robot.
    pub robot: RobotSpec,
    /// The motion capture's noise.
    pub noise: NoiseSpec,
    /// The pilot loop (`[loop]`).
    #[serde(rename = "loop")]
    pub loop_: LoopSpec,
    /// The pilots to run, by settings name (`rumbo`, `thesis`).
    pub controllers: BTreeMap<String, ControllerChoice>,
    /// The thesis's figures, by metric name.
    pub thesis: BTreeMap<String, f64>,
    /// The bounds a run must meet, by `<metric>_below` name.
    pub expect: BTreeMap<String, f64>,
}

/// Errors of loading a scenario.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: {reason}")]
    /// A scenario file cannot be read or parsed.
    Load {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
}

/// The folder of the scenario files: `$RUMBO_SCENARIOS`, else `scenarios/` found upwards
/// from the current directory or the executable's.
pub fn scenarios_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("RUMBO_SCENARIOS") {
        return PathBuf::from(dir);
    }
    let mut starts = vec![std::env::current_dir().unwrap_or_default()];
    if let Ok(exe) = std::env::current_exe() {
        starts.push(exe);
    }
    for start in starts {
        for dir in start.ancestors() {
            let candidate = dir.join("scenarios");
            if candidate.join("e1.toml").is_file() {
                return candidate;
            }
        }
    }
    PathBuf::from("scenarios")
}

fn load<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ScenarioError> {
    let err = |reason: String| ScenarioError::Load {
        path: path.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    toml::from_str(&text).map_err(|e| err(e.to_string()))
}

/// E1 or E2 from `dir/<name>.toml`.
pub fn tracking(dir: &Path, name: &str) -> Result<TrackingScenario, ScenarioError> {
    load(&dir.join(format!("{name}.toml")))
}

/// E3 from `dir/e3.toml`.
pub fn mission(dir: &Path) -> Result<MissionScenario, ScenarioError> {
    load(&dir.join("e3.toml"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_omitted_option_is_unset_and_a_required_field_is_required() {
        let choice: ControllerChoice = toml::from_str(r#"law = "de_luca""#).unwrap();
        assert_eq!(choice.law, "de_luca");
        assert!(choice.preset.is_none() && choice.output.is_none());
        assert!(choice.latency_compensation.is_none());
        assert_eq!([choice.k1, choice.k2, choice.k3, choice.k4], [None; 4]);
        let given: ControllerChoice = toml::from_str("law = \"de_luca\"\nk2 = 4.0").unwrap();
        assert_eq!(given.k2, Some(4.0));
        assert!(
            toml::from_str::<ControllerChoice>("k1 = 1.0").is_err(),
            "law is required"
        );
        let spec: LoopSpec =
            toml::from_str("rate_hz = 10.0\nsteady_after = 5.0\nclock = \"lockstep\"").unwrap();
        assert!(spec.goal_tolerance.is_none());
    }
}
