//! Scenario files (`configs/scenarios/*.toml`): map, robot, start and goal, plant constants, lidar
//! model, obstacles. Parsed once with `shared_types::config::parse` (style.md: typed config,
//! `deny_unknown_fields`, every error naming file, key, line and reason), then checked against the
//! map: obstacles must lie on it, start and goal must leave the footprint free.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use shared_types::config::{self, ConfigError, Problems, RobotConfig, Validate};
use shared_types::map::load_map;
use shared_types::Pose2;

use crate::emulator::EmulatorConfig;
use crate::world::{Obstacle, Shape, World};

/// The whole scenario file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// One line saying what the scenario tests.
    #[serde(default)]
    pub description: String,
    /// The map_server YAML, relative to the scenario file.
    pub map: PathBuf,
    /// The robot configuration, relative to the scenario file.
    pub robot: PathBuf,
    /// Where `base` starts in `map`.
    pub start: PoseConfig,
    /// Where the operator sends the robot (read by the operator tool, not by the simulator).
    pub goal: PoseConfig,
    /// Seed of every random draw (lateral drift, range noise).
    #[serde(default)]
    pub seed: u64,
    /// Motor plant constants.
    #[serde(default)]
    pub plant: PlantConfig,
    /// Encoder output.
    #[serde(default)]
    pub encoder: EncoderConfig,
    /// Lidar model.
    #[serde(default)]
    pub lidar: LidarConfig,
    /// The SCIP emulator: pty symlink, device model, fault injection (`sim::emulator::EmulatorConfig`).
    #[serde(default = "default_emulator")]
    pub emulator: EmulatorConfig,
    /// Obstacles that are not on the map.
    #[serde(default)]
    pub obstacles: Vec<ObstacleConfig>,
    /// Faults on the robot itself (`kind = "kidnap"`, [`crate::faults`]).
    #[serde(default)]
    pub faults: Vec<crate::faults::FaultConfig>,
}

/// A pose written as a table `{ x, y, theta }` (m, m, rad).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseConfig {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
}

impl PoseConfig {
    /// As a `Pose2`.
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.x, self.y, self.theta)
    }
}

/// What the motor controller does when no duty arrives for `duty_timeout_s`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum OnDutyTimeout {
    /// Keep the last duty, as real PWM pins do (the dangerous default the rt-loop must handle).
    #[default]
    Hold,
    /// A watchdog that sets both duties to 0.5.
    Neutral,
}

/// `[plant]`: the motor plant (thesis §2–§3: IT1 behaviour, Table 6-1 efficiency).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Plant stepping rate (Hz), ≥ 1000.
    pub rate_hz: f64,
    /// First-order lag of the wheel speed (s).
    pub time_constant_s: f64,
    /// Standard deviation of the lateral drift per metre driven (drawn once per run: "a few cm
    /// with no pattern", thesis §3).
    pub lateral_drift_per_m: f64,
    /// Time without a new duty after which `on_duty_timeout` applies (s).
    pub duty_timeout_s: f64,
    /// Hold the last duty or go neutral.
    pub on_duty_timeout: OnDutyTimeout,
    /// `[[duty, efficiency], …]`; empty = derived from thesis Table 6-1.
    pub efficiency: Vec<[f64; 2]>,
}

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig {
            rate_hz: 1000.0,
            time_constant_s: 0.1,
            lateral_drift_per_m: 0.0,
            duty_timeout_s: 0.1,
            on_duty_timeout: OnDutyTimeout::Hold,
            efficiency: Vec::new(),
        }
    }
}

/// `[encoder]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderConfig {
    /// Publish `sim/encoder`.
    #[serde(default)]
    pub enabled: bool,
}

/// `[lidar]`: the URG-04LX model (thesis §4).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarConfig {
    /// Gaussian range noise, standard deviation (m).
    pub range_noise_m: f64,
    /// Farthest range returned; beyond it the beam reports error code 0 (m).
    pub max_range_m: f64,
}

fn default_emulator() -> EmulatorConfig {
    EmulatorConfig::new("/tmp/sim-lidar")
}

impl Default for LidarConfig {
    fn default() -> Self {
        LidarConfig { range_noise_m: 0.0, max_range_m: 5.6 }
    }
}

/// Kind of obstacle shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapeKind {
    /// A rectangle (`size`, `yaw`).
    Box,
    /// A disc (`radius`).
    Circle,
}

/// `[[obstacles]]`: one obstacle with its schedule.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    /// Name for messages.
    #[serde(default)]
    pub name: String,
    /// Box or circle.
    pub shape: ShapeKind,
    /// Box edge lengths [along x, along y] before `yaw` (m).
    pub size: Option<[f64; 2]>,
    /// Box rotation (rad).
    #[serde(default)]
    pub yaw: f64,
    /// Circle radius (m).
    pub radius: Option<f64>,
    /// Fixed centre [x, y] (m); or give `waypoints`.
    pub at: Option<[f64; 2]>,
    /// `[[t, x, y], …]`: centre at scenario time t; straight lines between, held before and after.
    pub waypoints: Option<Vec<[f64; 3]>>,
    /// Scenario time it appears (s).
    #[serde(default)]
    pub appear_s: f64,
    /// Scenario time it disappears (s); never when absent.
    pub disappear_s: Option<f64>,
}

impl ObstacleConfig {
    fn to_obstacle(&self, index: usize) -> Result<Obstacle, (String, String)> {
        let key = |k: &str| format!("obstacles[{index}].{k}");
        let shape = match (self.shape, self.size, self.radius) {
            (ShapeKind::Box, Some([sx, sy]), None) => {
                if !(sx > 0.0 && sy > 0.0 && sx.is_finite() && sy.is_finite()) {
                    return Err((key("size"), format!("box edges must be finite and > 0, got [{sx}, {sy}]")));
                }
                Shape::Box { half_x: sx / 2.0, half_y: sy / 2.0, yaw: self.yaw }
            }
            (ShapeKind::Circle, None, Some(r)) => {
                if !(r > 0.0 && r.is_finite()) {
                    return Err((key("radius"), format!("must be finite and > 0, got {r}")));
                }
                Shape::Circle { radius: r }
            }
            (ShapeKind::Box, _, _) => return Err((key("shape"), "a box needs `size = [x, y]` and no `radius`".into())),
            (ShapeKind::Circle, _, _) => return Err((key("shape"), "a circle needs `radius` and no `size`".into())),
        };
        let waypoints = match (&self.at, &self.waypoints) {
            (Some([x, y]), None) => vec![(0.0, *x, *y)],
            (None, Some(w)) if !w.is_empty() => w.iter().map(|&[t, x, y]| (t, x, y)).collect(),
            _ => return Err((key("at"), "give exactly one of `at = [x, y]` or a non-empty `waypoints = [[t, x, y], …]`".into())),
        };
        if waypoints.iter().any(|(t, x, y)| !(t.is_finite() && x.is_finite() && y.is_finite())) {
            return Err((key("waypoints"), "all numbers must be finite".into()));
        }
        if waypoints.windows(2).any(|w| w[1].0 <= w[0].0) {
            return Err((key("waypoints"), "times must increase strictly".into()));
        }
        let disappear_s = self.disappear_s.unwrap_or(f64::INFINITY);
        if !self.appear_s.is_finite() || disappear_s <= self.appear_s {
            return Err((key("disappear_s"), format!("must be after appear_s ({})", self.appear_s)));
        }
        let name = if self.name.is_empty() { format!("obstacle {index}") } else { self.name.clone() };
        Ok(Obstacle { name, shape, waypoints, appear_s: self.appear_s, disappear_s })
    }
}

/// A loaded scenario: the file plus the map, the robot and the obstacles it names.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Where it came from.
    pub path: PathBuf,
    /// The parsed file.
    pub file: ScenarioFile,
    /// The robot configuration.
    pub robot: RobotConfig,
    /// Map plus obstacles.
    pub world: World,
}

impl Scenario {
    /// Loads and checks a scenario file and everything it names.
    pub fn load(path: &Path) -> Result<Scenario, ConfigError> {
        let file: ScenarioFile = config::load(path)?;
        Scenario::from_file(path, file)
    }

    /// Parses scenario `text` as if read from `path` (relative paths resolve against `path`).
    pub fn parse(path: &Path, text: &str) -> Result<Scenario, ConfigError> {
        let file: ScenarioFile = config::parse(path, text)?;
        Scenario::from_file(path, file)
    }

    fn from_file(path: &Path, file: ScenarioFile) -> Result<Scenario, ConfigError> {
        let base = path.parent().unwrap_or(Path::new("."));
        let robot = config::load::<RobotConfig>(&config::resolve(base, &file.robot))?;
        let (_, grid) = load_map(&config::resolve(base, &file.map))
            .map_err(|e| ConfigError { file: path.to_path_buf(), key: Some("map".into()), line: None, reason: e.to_string() })?;
        let obstacles = file.obstacles.iter().enumerate().map(|(i, o)| o.to_obstacle(i)).collect::<Result<Vec<_>, _>>();
        // `validate` already reported these with a line; this only repeats the first for safety.
        let obstacles = obstacles.map_err(|(key, reason)| ConfigError { file: path.to_path_buf(), key: Some(key), line: None, reason })?;
        let world = World::new(grid, obstacles, &robot.geometry);
        Ok(Scenario { path: path.to_path_buf(), file, robot, world })
    }

    /// The same scenario with another robot (e.g. `configs/fast/robot.toml`, the motor
    /// controllers set for ×10 speed): the plant must be the robot the controllers drive.
    pub fn with_robot(mut self, robot: RobotConfig) -> Scenario {
        self.world = World::new(self.world.grid().clone(), self.world.obstacles().to_vec(), &robot.geometry);
        self.robot = robot;
        self
    }

    /// Start and goal must leave the footprint free. Validation checks this for the file's own
    /// robot; call it again after [`Scenario::with_robot`], whose body may be larger.
    pub fn check_poses(&self) -> Result<(), ConfigError> {
        for (key, pose) in [("start", self.file.start.pose()), ("goal", self.file.goal.pose())] {
            if let Some(what) = self.world.footprint_blocked(pose, 0.0) {
                let g = &self.robot.geometry;
                let reason = format!("the {} m × {} m footprint at ({}, {}, {}) overlaps {what}", g.length_m, g.width_m, pose.x, pose.y, pose.theta);
                return Err(ConfigError { file: self.path.clone(), key: Some(key.into()), line: None, reason });
            }
        }
        Ok(())
    }

    /// The start pose.
    pub fn start(&self) -> Pose2 {
        self.file.start.pose()
    }
}

impl Validate for ScenarioFile {
    fn validate(&self, base_dir: &Path, p: &mut Problems) {
        let map = config::resolve(base_dir, &self.map);
        let robot = config::resolve(base_dir, &self.robot);
        p.file_exists("map", &map);
        p.file_exists("robot", &robot);
        for (key, pose) in [("start", &self.start), ("goal", &self.goal)] {
            p.finite(&format!("{key}.x"), pose.x);
            p.finite(&format!("{key}.y"), pose.y);
            p.finite(&format!("{key}.theta"), pose.theta);
        }
        if !(self.plant.rate_hz.is_finite() && self.plant.rate_hz >= 1000.0) {
            p.push("plant.rate_hz", format!("must be ≥ 1000 Hz, got {}", self.plant.rate_hz));
        }
        p.positive("plant.time_constant_s", self.plant.time_constant_s);
        p.non_negative("plant.lateral_drift_per_m", self.plant.lateral_drift_per_m);
        p.positive("plant.duty_timeout_s", self.plant.duty_timeout_s);
        for [duty, eta] in &self.plant.efficiency {
            if !((0.0..0.5).contains(duty) && *eta > 0.0 && *eta <= 1.0) {
                p.push("plant.efficiency", format!("rows are [duty in 0…0.5, efficiency in (0, 1]], got [{duty}, {eta}]"));
            }
        }
        p.non_negative("lidar.range_noise_m", self.lidar.range_noise_m);
        p.in_range("lidar.max_range_m", self.lidar.max_range_m, 0.02, 5.6);
        if let Err(reason) = self.emulator.check() {
            // The emulator names its own sub-key first (`faults.stall.duration_s: …`).
            let (sub, why) = reason.split_once(": ").unwrap_or(("", reason.as_str()));
            p.push(if sub.is_empty() { "emulator".to_string() } else { format!("emulator.{sub}") }, why.to_string());
        }
        crate::faults::validate(&self.faults, p);
        let obstacles: Vec<_> = self.obstacles.iter().enumerate().map(|(i, o)| o.to_obstacle(i)).collect();
        for (key, reason) in obstacles.iter().filter_map(|o| o.as_ref().err()) {
            p.push(key.clone(), reason.clone());
        }
        if !p.is_empty() {
            return;
        }
        // Checks against the map and the body: only when the files are there and well-formed.
        let (Ok(robot), Ok((_, grid))) = (config::load::<RobotConfig>(&robot), load_map(&map)) else { return };
        let obstacles: Vec<Obstacle> = obstacles.into_iter().flatten().collect();
        let world = World::new(grid, obstacles, &robot.geometry);
        for (i, o) in world.obstacles().iter().enumerate() {
            for &(_, x, y) in &o.waypoints {
                if !world.grid().contains(x, y) {
                    let (w, h) = world.grid().size_m();
                    let origin = world.grid().origin;
                    p.push(format!("obstacles[{i}].{}", if o.waypoints.len() == 1 { "at" } else { "waypoints" }),
                        format!("`{}` centre ({x}, {y}) is off the map (x {}…{}, y {}…{})", o.name, origin.x, origin.x + w, origin.y, origin.y + h));
                }
            }
        }
        for (key, pose) in [("start", self.start.pose()), ("goal", self.goal.pose())] {
            if let Some(what) = world.footprint_blocked(pose, 0.0) {
                p.push(key, format!("the robot footprint at ({}, {}, {}) overlaps {what}", pose.x, pose.y, pose.theta));
            }
        }
    }
}
