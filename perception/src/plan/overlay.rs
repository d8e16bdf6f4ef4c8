//! The obstacle overlay: cells of unknown objects seen in recent scans (thesis §6 step 7 gives
//! their points in `map`), each kept until `obstacle_persistence_s` after it was last seen, so an
//! object that leaves is cleared and a flickering one does not make the plan flap.

use std::collections::HashMap;

use super::planner::GridFrame;

/// Overlay cells with the scan time each was last seen (s, the caller's clock).
#[derive(Debug, Clone, Default)]
pub struct ObstacleOverlay {
    persistence_s: f64,
    last_seen: HashMap<usize, f64>,
    off_map: usize,
}

/// What an update changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OverlayChange {
    /// Cells that were not in the overlay before.
    pub added: usize,
    /// Cells that expired.
    pub removed: usize,
}

impl ObstacleOverlay {
    /// An empty overlay whose cells expire `persistence_s` after they were last seen.
    pub fn new(persistence_s: f64) -> ObstacleOverlay {
        ObstacleOverlay { persistence_s, ..ObstacleOverlay::default() }
    }

    /// Adds the obstacle points of a scan taken at `scan_time_s` (points in `map`, metres), then
    /// drops cells not seen for longer than the persistence. Points off the grid or not finite
    /// are skipped and counted ([`ObstacleOverlay::off_map_points`]).
    pub fn update(&mut self, frame: &GridFrame, scan_time_s: f64, points_in_map: &[(f64, f64)]) -> OverlayChange {
        let mut change = OverlayChange::default();
        for &(x, y) in points_in_map {
            match frame.to_grid(x, y) {
                Some(g) => {
                    if self.last_seen.insert(frame.index(g), scan_time_s).is_none() {
                        change.added += 1;
                    }
                }
                None => self.off_map += 1,
            }
        }
        let before = self.last_seen.len();
        let keep = self.persistence_s;
        self.last_seen.retain(|_, seen| scan_time_s - *seen <= keep);
        change.removed = before - self.last_seen.len();
        change
    }

    /// The overlay's cells (grid indices), in no particular order.
    pub fn cells(&self) -> impl Iterator<Item = usize> + '_ {
        self.last_seen.keys().copied()
    }

    /// True when `cell` is in the overlay.
    pub fn contains(&self, cell: usize) -> bool {
        self.last_seen.contains_key(&cell)
    }

    /// Cells in the overlay.
    pub fn len(&self) -> usize {
        self.last_seen.len()
    }

    /// True when no cell is in the overlay.
    pub fn is_empty(&self) -> bool {
        self.last_seen.is_empty()
    }

    /// Points skipped so far because they were off the grid or not finite.
    pub fn off_map_points(&self) -> usize {
        self.off_map
    }
}
