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
    pub a1: f64,
    pub a2: f64,
    pub w1: f64,
    pub w2: f64,
    pub phi1: f64,
    pub phi2: f64,
    pub center: [f64; 2],
    pub duration: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurveSpec {
    pub epicycle: EpicycleSpec,
}

/// The robot (the AmigoBot of docs/design.md, "Robot defaults").
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    pub mass: f64,
    pub inertia: f64,
    pub com_offset: f64,
    pub wheel_radius: f64,
    pub half_track: f64,
    pub model: String,
    pub input_mode: String,
}

/// Motion capture.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    pub position_stddev: f64,
    pub heading_stddev: f64,
    pub latency: f64,
    pub dropout_probability: f64,
    pub rate_hz: f64,
    pub resolution: f64,
    pub seed: u64,
}

/// The pilot loop.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopSpec {
    pub rate_hz: f64,
    pub steady_after: f64,
    pub clock: String,
    #[serde(default)]
    pub goal_tolerance: Option<f64>,
}

/// A pilot: a law and its options, as the scenario spells them.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerChoice {
    pub law: String,
    #[serde(default)]
    pub preset: Option<String>,
    #[serde(default)]
    pub output: Option<String>,
    #[serde(default)]
    pub latency_compensation: Option<bool>,
    #[serde(default)]
    pub k1: Option<f64>,
    #[serde(default)]
    pub k2: Option<f64>,
    #[serde(default)]
    pub k3: Option<f64>,
    #[serde(default)]
    pub k4: Option<f64>,
}

/// Where E1/E2 start: `offset` m to the right of the curve's start, facing along it.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffsetStart {
    pub offset: f64,
}

/// E1 or E2: tracking the epicycle.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackingScenario {
    pub id: String,
    pub title: String,
    pub curve: CurveSpec,
    pub robot: RobotSpec,
    pub start: OffsetStart,
    pub noise: NoiseSpec,
    #[serde(rename = "loop")]
    pub loop_: LoopSpec,
    pub controllers: BTreeMap<String, ControllerChoice>,
    pub thesis: BTreeMap<String, f64>,
    pub expect: BTreeMap<String, f64>,
}

/// E3's start pose.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseStart {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

/// E3's planning footprint.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FootprintSpec {
    pub square_half_side: f64,
    pub margin: f64,
}

/// E3's trajectory limits.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsSpec {
    pub max_speed: f64,
    pub max_acceleration: f64,
    pub max_turn_rate: f64,
    pub max_wheel_speed: f64,
    pub wheel_radius: f64,
    pub half_track: f64,
}

/// E3: the full mission.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionScenario {
    pub id: String,
    pub title: String,
    /// The map file, relative to the scenario's folder (benchmark JSON format).
    pub map: String,
    pub goal: [f64; 2],
    pub algorithm: String,
    pub start: PoseStart,
    pub footprint: FootprintSpec,
    pub limits: LimitsSpec,
    pub robot: RobotSpec,
    pub noise: NoiseSpec,
    #[serde(rename = "loop")]
    pub loop_: LoopSpec,
    pub controllers: BTreeMap<String, ControllerChoice>,
    pub thesis: BTreeMap<String, f64>,
    pub expect: BTreeMap<String, f64>,
}

/// Errors of loading a scenario.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: {reason}")]
    Load { path: String, reason: String },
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
