//! The per-scan localisation against the map, thesis §6 steps 1 and 3–7 in order. The caller owns
//! time and I/O; this keeps only the previous filtered scan, which the obstacle filter needs.

use shared_types::config::perception::{Filters, Icp, Obstacles};
use shared_types::config::PerceptionConfig;
use shared_types::Pose2;

use super::few_points::FewPointProof;
use super::occlusion::through_walls;
use super::points::is_valid_range;
pub use super::miss::Miss;
use super::refine::{refine, Gate, MatchOutcome, Rejection};
use super::wall_match::match_on_walls;
use super::{extract_obstacles, median_filter, reduction_filter, scan_to_points, unknown_object_filter};
use super::{Cloud, DistanceGrid, IcpResult, LocalizeError, Metric, ScanGeometry, SearchWindow};

/// Below this fraction of points kept by the unknown-object filter the guess is distrusted.
const MIN_KEPT_FRACTION: f64 = 0.5;

/// A match is tried again when rejected, when fewer of its own (filtered) points than this found
/// a correspondence — a correct match leaves only noise outside the final limit — …
const RETRY_BELOW_INLIER_RATIO: f64 = 0.9;
/// … or when it explains less than this fraction of the whole scan (points within the
/// extraction distance of the map). A correct match explains ~1.0 in the empty lab and ~0.8 with
/// a fifth of the beams on unknown boxes.
const RETRY_BELOW_EXPLAINED: f64 = 0.7;

/// A scan whose misses would contradict the map is still consistent with it when fewer than
/// this fraction of its points lie beyond a mapped wall at the guess or at the match
/// ([`super::occlusion`]): what the map does not explain is short of its walls, occluders.
const MAX_THROUGH_FRACTION: f64 = 0.05;

/// A point within this (m) of a wall at the guess counts as near one …
const NEAR_WALL_M: f64 = 0.05;
/// … and below this fraction of such points the pre-alignment runs before ICP from the guess.
/// Depot benchmark (seeds 11, 12): at 0.3 m / 15° off ~95 % of the scans are below it, at
/// 0.1 m / 5° about a third; accepted / within 2 cm / beyond 5 cm came out the same or better
/// than with ICP from the guess first (seed 12 at 0.1 m / 5°: 186 / 184 / 0 where it gave
/// 186 / 182 / 0). The committed lab runs' tracking scans lie at 0.33 or above and replay as
/// before; 0.5 would have sent a quarter of them to the search first (a different, equally
/// accepted fix, up to 0.25 mm away), so the margin to tracking is thin and stays so.
const NEAR_WALL_FRACTION: f64 = 0.3;

/// One registration and what it leaves unexplained.
struct Candidate {
    /// The refinement and the gate's verdict.
    refined: MatchOutcome,
    /// Points (in `map`) farther than the extraction distance from the map at `icp.pose`.
    obstacles: Vec<[f64; 2]>,
    /// 1 − obstacles / points of the whole scan.
    explained: f64,
    /// The ICP input: the obstacle-filtered points or, on a retry, all of them.
    source_is_all: bool,
}

impl Candidate {
    /// Accepted beats rejected, then more of the scan explained, then lower RMS.
    fn beats(&self, other: &Candidate) -> bool {
        (self.accepted(), self.explained, -self.refined.icp.rms_m) > (other.accepted(), other.explained, -other.refined.icp.rms_m)
    }

    fn accepted(&self) -> bool {
        self.refined.accepted()
    }

    /// Accepted and nothing left to retry for.
    fn good(&self) -> bool {
        self.accepted() && self.refined.icp.inlier_ratio >= RETRY_BELOW_INLIER_RATIO && self.explained >= RETRY_BELOW_EXPLAINED
    }
}

/// The parts of `perception.toml` localisation uses.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalizeParams {
    /// `[filters]`.
    pub filters: Filters,
    /// `[obstacles]`.
    pub obstacles: Obstacles,
    /// `[icp]`.
    pub icp: Icp,
    /// ICP correspondence metric (not in the config file: [`Metric::PointToLine`] unless a
    /// benchmark compares).
    pub metric: Metric,
    /// The quality gate every match passes before it is used ([`super::refine`]).
    pub gate: Gate,
    /// Where the pre-alignment searches when the match from the guess is doubtful
    /// ([`super::prealign`]).
    pub window: SearchWindow,
}

impl From<&PerceptionConfig> for LocalizeParams {
    fn from(config: &PerceptionConfig) -> LocalizeParams {
        LocalizeParams { filters: config.filters.clone(), obstacles: config.obstacles.clone(), icp: config.icp.clone(), metric: Metric::default(), gate: Gate::from_icp(&config.icp), window: SearchWindow::default() }
    }
}

/// What one scan gave.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanOutcome {
    /// Median- and reduction-filtered points, in `base`.
    pub points_in_base: Vec<[f64; 2]>,
    /// The points that went into ICP (unknown objects removed), in `base`.
    pub matched_in_base: Vec<[f64; 2]>,
    /// The match; `None` when fewer than 3 points were left to match.
    pub icp: Option<IcpResult>,
    /// The gate's verdict on the match (with the reason when rejected); `None` as for `icp`.
    pub refined: Option<MatchOutcome>,
    /// `map_from_base`: the match when accepted, otherwise the guess.
    pub pose_in_map: Pose2,
    /// The match was accepted (a pose fix may be sent).
    pub localized: bool,
    /// Why not, when not `localized`.
    pub miss: Option<Miss>,
    /// Points farther than the extraction distance from the map, placed by `pose_in_map`, in `map`.
    pub obstacles_in_map: Vec<[f64; 2]>,
}

/// Filtered ranges → points in `base`: median over beams, polar → Cartesian, reduction.
pub fn filtered_points(ranges: &[f64], geometry: &ScanGeometry, base_from_laser: &Pose2, filters: &Filters) -> Result<Vec<[f64; 2]>, LocalizeError> {
    geometry.check()?;
    let smoothed = median_filter(ranges, filters.median_window, |r| is_valid_range(r, geometry, filters));
    let points = scan_to_points(&smoothed, geometry, base_from_laser, filters);
    Ok(reduction_filter(&points, filters.reduction_radius_m))
}

/// Localisation against one map.
#[derive(Debug)]
pub struct Localizer {
    map: Cloud,
    field: DistanceGrid,
    params: LocalizeParams,
    base_from_laser: Pose2,
    previous_in_map: Option<Cloud>,
    /// Decides scans under the gate's `min_inliers` ([`super::few_points`]); `None`: refused.
    few: Option<Box<FewPointProof>>,
}

impl Localizer {
    /// A localiser on `map` (see [`super::map_cloud()`]) for a laser mounted at `base_from_laser`.
    pub fn new(map: Cloud, params: LocalizeParams, base_from_laser: Pose2) -> Localizer {
        let field = DistanceGrid::new(&map);
        Localizer { map, field, params, base_from_laser, previous_in_map: None, few: None }
    }

    /// Scans with fewer points than the gate needs are decided by `proof` (the global
    /// few-point rule on the tracker's window, [`super::few_points`]) instead of refused.
    pub fn with_few_point_proof(mut self, proof: FewPointProof) -> Localizer {
        self.few = Some(Box::new(proof));
        self
    }

    /// The map cloud.
    pub fn map(&self) -> &Cloud {
        &self.map
    }

    /// The laser's mount pose in `base`.
    pub fn base_from_laser(&self) -> &Pose2 {
        &self.base_from_laser
    }

    /// The parameters it localises with.
    pub fn params(&self) -> &LocalizeParams {
        &self.params
    }

    /// Forgets the previous scan (after a relocalisation or a long pause: the next scan is
    /// filtered against the map alone).
    pub fn forget_previous(&mut self) {
        self.previous_in_map = None;
    }

    fn candidate(&self, source: &[[f64; 2]], all: &[[f64; 2]], start: Pose2) -> Candidate {
        let refined = refine(&self.map, source, start, &self.params.icp, self.params.metric, &self.params.gate);
        let obstacles = extract_obstacles(all, &refined.pose, &self.map, self.params.obstacles.extraction_distance_m);
        let explained = 1.0 - obstacles.len() as f64 / all.len().max(1) as f64;
        Candidate { refined, obstacles, explained, source_is_all: source.len() == all.len() }
    }

    /// ICP from the guess on the filtered points; when that match is doubtful, again on all
    /// points from the best pose of a correlative search around the guess, keeping the better.
    /// The obstacle filter trusts the guess: with the guess 0.6 m off along the lab table it
    /// removes exactly the points that contradict the wrong fit, hence all points for the retry.
    /// The search's ±16° replaced ICP retries from the guess turned by ±7.5°: a heading error
    /// moves far walls out of ICP's first correspondence limit, the search does not need one
    /// (issue 18: at 0.3 m / 15° off it put 186 of the 200 depot scans in ICP's basin where the
    /// turned retries got 78, and costs less than the three retries did).
    ///
    /// When fewer than [`NEAR_WALL_FRACTION`] of the points lie near a wall at the guess, the
    /// guess is far off and ICP from it mostly wasted (issue 18, speed): the search goes first,
    /// and ICP from the guess only runs when the match from the search is not good.
    fn best_match(&self, filtered: &[[f64; 2]], all: &[[f64; 2]], guess: Pose2) -> Candidate {
        // No retry can match more points than the scan has.
        let retry = all.len() >= self.params.gate.min_inliers;
        if retry && self.near_wall_fraction(all, guess) < NEAR_WALL_FRACTION {
            if let Some(aligned) = self.field.align(all, guess, self.params.window) {
                let c = self.candidate(all, all, aligned.pose);
                if c.good() {
                    return c;
                }
                let best = self.candidate(filtered, all, guess);
                return if c.beats(&best) { c } else { best };
            }
        }
        let best = self.candidate(filtered, all, guess);
        if best.good() || !retry {
            return best;
        }
        match self.field.align(all, guess, self.params.window) {
            Some(aligned) => {
                let c = self.candidate(all, all, aligned.pose);
                if c.beats(&best) {
                    c
                } else {
                    best
                }
            }
            None => best,
        }
    }

    /// `miss` (one that contradicts the map) as [`Miss::Occluded`] when fewer than
    /// [`MAX_THROUGH_FRACTION`] of `points` lie beyond a mapped wall at `guess` or at `matched`:
    /// the evidence against a pose is a beam through a wall, not a point the map lacks. Both
    /// must be contradicted: the guess can be a degree off while the robot turns (soak seed 1
    /// run 6: 15–17 mm residuals while aligning, far beams past wall ends at the guess), and a
    /// scan consistent with the map at the match is the "fits elsewhere" case, which the
    /// whole-map search and the terrible-fit rule judge (`relocalise.rs`), not this count.
    fn occluded(&self, miss: Miss, points: &[[f64; 2]], guess: Pose2, matched: Pose2, explained: f64) -> Miss {
        let n = points.len().max(1) as f64;
        let at = |pose: Pose2| through_walls(&self.map, points, pose, &self.base_from_laser) as f64 / n;
        let mut through = at(guess);
        if through >= MAX_THROUGH_FRACTION {
            through = through.min(at(matched));
        }
        tracing::trace!(through, %miss, "miss checked for beams through walls");
        let rejection = match miss {
            Miss::Rejected(r) => Some(r),
            _ => None,
        };
        if through < MAX_THROUGH_FRACTION {
            Miss::Occluded { rejection, explained, through_walls: through }
        } else {
            miss
        }
    }

    /// A scan under the gate's `min_inliers` decided by the few-point proof around `guess`
    /// ([`super::few_points`]); `None`: refused, or no proof or raw scan to run it on.
    fn few_point_match(&mut self, points: &[[f64; 2]], scan: Option<(&[f64], &ScanGeometry)>, guess: Pose2) -> Option<Candidate> {
        let (scan, proof) = (scan?, self.few.as_mut()?);
        let (refined, obstacles, explained) = proof.decide(points, scan, guess, &self.map, &self.params)?;
        Some(Candidate { refined, obstacles, explained, source_is_all: true })
    }

    /// The fraction of `points` (in `base`) within [`NEAR_WALL_M`] of a wall at `guess`, read off
    /// the pre-alignment's field (one lookup per point).
    fn near_wall_fraction(&self, points: &[[f64; 2]], guess: Pose2) -> f64 {
        let near = points
            .iter()
            .filter(|p| {
                let (x, y) = guess.transform_point(p[0], p[1]);
                self.field.cost_at(x, y) < NEAR_WALL_M * NEAR_WALL_M
            })
            .count();
        near as f64 / points.len().max(1) as f64
    }

    /// One scan: `ranges` (m, raw, error codes included) with their `geometry`, and the initial
    /// guess `map_from_base` (the model pose at the scan's time).
    pub fn process(&mut self, ranges: &[f64], geometry: &ScanGeometry, guess: Pose2) -> Result<ScanOutcome, LocalizeError> {
        if !guess.is_finite() {
            return Err(LocalizeError::BadScan(format!("non-finite initial guess {guess:?}")));
        }
        let points_in_base = filtered_points(ranges, geometry, &self.base_from_laser, &self.params.filters)?;
        self.locate_scan(points_in_base, Some((ranges, geometry)), guess)
    }

    /// Steps 5–7 on already filtered points (from [`filtered_points`], in `base`), so a caller can
    /// time the filters and the match separately. Without the raw scan a few-point scan is
    /// refused (the proof checks beams, [`Localizer::locate_scan`]).
    pub fn locate(&mut self, points_in_base: Vec<[f64; 2]>, guess: Pose2) -> Result<ScanOutcome, LocalizeError> {
        self.locate_scan(points_in_base, None, guess)
    }

    /// As [`Localizer::locate`], with the raw scan the points came from (`ranges`, m, and their
    /// geometry), which a few-point scan's proof needs.
    pub fn locate_scan(&mut self, points_in_base: Vec<[f64; 2]>, scan: Option<(&[f64], &ScanGeometry)>, guess: Pose2) -> Result<ScanOutcome, LocalizeError> {
        if !guess.is_finite() {
            return Err(LocalizeError::BadScan(format!("non-finite initial guess {guess:?}")));
        }
        let mut matched_in_base =
            unknown_object_filter(&points_in_base, &guess, self.previous_in_map.as_ref(), &self.map, &self.params.obstacles);
        // When the filter calls most of the scan unknown, the guess is far more likely off than
        // the room new (0.3 m and 15° move a wall 3 m away by 0.8 m): match every point and let
        // ICP's shrinking correspondence limit drop the objects instead.
        if (matched_in_base.len() as f64) < MIN_KEPT_FRACTION * points_in_base.len() as f64 {
            matched_in_base.clone_from(&points_in_base);
        }
        if matched_in_base.len() < 3 {
            let obstacles_in_map = extract_obstacles(&points_in_base, &guess, &self.map, self.params.obstacles.extraction_distance_m);
            return Ok(ScanOutcome { points_in_base, matched_in_base, icp: None, refined: None, pose_in_map: guess, localized: false, miss: Some(Miss::NoPoints), obstacles_in_map });
        }
        let mut best = self.best_match(&matched_in_base, &points_in_base, guess);
        // The config's inlier ratio also bounds the share of the whole scan the map must explain.
        let mut localized = best.accepted() && best.explained >= self.params.icp.min_inlier_ratio;
        if !localized {
            // Refused: again on the wall points alone, the occluders set aside ([`super::wall_match`]).
            match match_on_walls(&self.map, &self.params, &self.base_from_laser, &points_in_base, best.refined.pose, MAX_THROUGH_FRACTION) {
                Ok(m) => {
                    let obstacles = extract_obstacles(&points_in_base, &m.refined.pose, &self.map, self.params.obstacles.extraction_distance_m);
                    matched_in_base = m.split.wall;
                    best = Candidate { refined: m.refined, obstacles, explained: m.split.near as f64 / points_in_base.len().max(1) as f64, source_is_all: false };
                    localized = true;
                }
                Err(why) => tracing::trace!(?why, "no match on the wall points"),
            }
        }
        if !localized {
            if let Some(c) = self.few_point_match(&points_in_base, scan, guess) {
                matched_in_base.clone_from(&points_in_base);
                localized = c.explained >= self.params.icp.min_inlier_ratio;
                if localized {
                    best = c;
                }
            }
        }
        let inliers = best.refined.icp.inliers;
        let mut miss = match best.refined.rejection {
            Some(rejection @ Rejection::Residuals { .. }) if inliers < self.params.gate.min_inliers => Some(Miss::Weak { rejection, inliers }),
            Some(r) => Some(Miss::Rejected(r)),
            None if !localized => Some(Miss::Unexplained(best.explained)),
            None => None,
        };
        if let Some(m) = miss.filter(Miss::contradicts_map) {
            miss = Some(self.occluded(m, &points_in_base, guess, best.refined.pose, best.explained));
        }
        if best.source_is_all {
            matched_in_base.clone_from(&points_in_base);
        }
        let (pose_in_map, obstacles_in_map) = if localized {
            (best.refined.pose, best.obstacles)
        } else {
            (guess, extract_obstacles(&points_in_base, &guess, &self.map, self.params.obstacles.extraction_distance_m))
        };
        let (icp, refined) = (Some(best.refined.icp), Some(best.refined));
        if localized {
            // The previous filtered scan for the next d1 test: the points that went into the
            // match — after a retry on the whole scan, only those the map explains, so an
            // unknown object does not slip into the next match through d1.
            let placed: Vec<[f64; 2]> = matched_in_base
                .iter()
                .map(|p| {
                    let (x, y) = pose_in_map.transform_point(p[0], p[1]);
                    [x, y]
                })
                .filter(|&q| !best.source_is_all || self.map.closest_within(q, self.params.obstacles.extraction_distance_m).is_some())
                .collect();
            self.previous_in_map = Cloud::without_normals(placed, "previous scan").ok();
        }
        Ok(ScanOutcome { points_in_base, matched_in_base, icp, refined, pose_in_map, localized, miss, obstacles_in_map })
    }
}
