//! The planner's settings: the `[planner]` table plus the wheel track from `robot.toml`.

use shared_types::config::perception::{Planner as PlannerConfig, UnknownCells};

use super::timing::Limits;
use super::PlanError;

/// Everything the planner needs, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanSettings {
    /// The `[planner]` table.
    pub config: PlannerConfig,
    /// Distance between the driven wheels, B1 (m), `geometry.track_m`.
    pub track_m: f64,
}

impl PlanSettings {
    /// Settings from the parsed tables; re-checks what the planner relies on, so a hand-built
    /// config fails here with the key rather than deep inside a plan.
    pub fn new(config: &PlannerConfig, track_m: f64) -> Result<PlanSettings, PlanError> {
        let c = config;
        let positive = [
            ("planner.safety_distance_m", c.safety_distance_m),
            ("planner.path_spacing_m", c.path_spacing_m),
            ("planner.v_max_mps", c.v_max_mps),
            ("planner.a_max_mps2", c.a_max_mps2),
            ("planner.omega_max_radps", c.omega_max_radps),
            ("planner.alpha_max_radps2", c.alpha_max_radps2),
            ("planner.wheel_speed_max_mps", c.wheel_speed_max_mps),
            ("planner.smoothing_spacing_m", c.smoothing_spacing_m),
            ("geometry.track_m", track_m),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(PlanError::Setting { key, reason: format!("must be a finite number > 0, got {v}") });
            }
        }
        let non_negative = [
            ("planner.goal_tolerance_m", c.goal_tolerance_m),
            ("planner.replan_margin_m", c.replan_margin_m),
            ("planner.obstacle_persistence_s", c.obstacle_persistence_s),
            ("planner.slow_clearance_m", c.slow_clearance_m),
            ("planner.smoothing_margin_m", c.smoothing_margin_m),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(PlanError::Setting { key, reason: format!("must be a finite number ≥ 0, got {v}") });
            }
        }
        if !(0.01..=1.0).contains(&c.slow_speed_factor) {
            return Err(PlanError::Setting { key: "planner.slow_speed_factor", reason: format!("must be in [0.01, 1], got {}", c.slow_speed_factor) });
        }
        if c.replan_margin_m >= c.safety_distance_m {
            return Err(PlanError::Setting { key: "planner.replan_margin_m", reason: "must be below safety_distance_m".into() });
        }
        Ok(PlanSettings { config: c.clone(), track_m })
    }

    /// True when unknown cells are planned around.
    pub fn unknown_is_obstacle(&self) -> bool {
        self.config.unknown_cells == UnknownCells::Obstacle
    }

    /// The time law's limits.
    pub fn limits(&self) -> Limits {
        let c = &self.config;
        Limits {
            v_max: c.v_max_mps,
            a_max: c.a_max_mps2,
            omega_max: c.omega_max_radps,
            alpha_max: c.alpha_max_radps2,
            wheel_max: c.wheel_speed_max_mps,
            track: self.track_m,
            slow_from: c.safety_distance_m,
            slow_span: c.slow_clearance_m,
            slow_factor: c.slow_speed_factor,
        }
    }
}

/// `(d / resolution)²` in cells², rounded up (a cell at exactly the distance counts as clear);
/// values within 1e-6 of an integer snap to it, so 0.43 m at 0.01 m is 43², not 43² + 1.
pub fn squared_cells(distance_m: f64, resolution: f64) -> u32 {
    let x = (distance_m / resolution).powi(2);
    let snapped = if (x - x.round()).abs() < 1e-6 { x.round() } else { x.ceil() };
    snapped.min(u32::MAX as f64 - 1.0) as u32
}
