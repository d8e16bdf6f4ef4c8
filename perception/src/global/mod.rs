//! Global localisation from one scan (issue 13): no initial pose. The whole map is searched with
//! the correlative matcher ([`crate::correlative`], Hess et al. 2016 §V.C) for the best few
//! pairwise distinct poses (different places or headings, not neighbours); each is checked beam by
//! beam against the map ([`beams`]), since in a warehouse of straight shelves many places put
//! the points near walls. A pose is claimed only when the best candidate's beams agree and no
//! distinct candidate's beams agree nearly as well (among refined look-alikes the gate accepted,
//! one whose ICP cost is clearly higher is no rival, `refinement.rs`); the claim is refined by the ICP of
//! [`crate::localize`], whose quality gate must accept it and which must land where the search
//! said (a refinement that wanders off means the search's peak was not the scan's place).
//! Everything else is "cannot localise" or "ambiguous", with the reason; a doubtful pose is never
//! returned as a fix.

mod basin;
pub mod beams;
mod params;
mod refinement;

use std::collections::HashSet;

use shared_types::map::OccupancyGrid;
use shared_types::Pose2;

use crate::correlative::{CorrelativeError, CorrelativeMatcher, DistanceField, Distinct, Match, MatchGrid, SearchStats, SearchWindow, SubCell};
pub use beams::{check_beams, BeamCheck};
pub use params::GlobalParams;
use params::check_params;
use crate::localize::{filtered_points, map_cloud, Gate, IcpResult, LocalizeError, LocalizeParams, Localizer, MatchOutcome, ScanGeometry};

/// The distance field is exact up to this (m).
const FIELD_CAP_M: f64 = 0.5;

/// Why no pose was claimed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NotLocalized {
    /// The scan has too few usable beams.
    #[error("cannot localise: the scan has {points} usable points, at least {needed} are needed")]
    TooFewPoints {
        /// Filtered points of the scan.
        points: usize,
        /// [`GlobalParams::min_points`].
        needed: usize,
    },
    /// A scan with few points fits more distinct places than can be told apart.
    #[error("cannot localise: the scan has {points} usable points and at least {places} distinct places of the map fit it; too few to tell them apart")]
    TooManyPlaces {
        /// Filtered points of the scan.
        points: usize,
        /// Distinct places listed ([`GlobalParams::few_candidates`], the list was full).
        places: usize,
    },
    /// No pose of the map explains the scan well enough.
    #[error("cannot localise: no pose of the map scores {min_score:.2} or more (the scan fits nowhere)")]
    NoMatch {
        /// [`GlobalParams::min_score`].
        min_score: f64,
    },
    /// The best candidate's beams disagree with the map.
    #[error("cannot localise: the best candidate's beams agree {:.2} with the map ({:.2} with short beams neutral), at least {min_agreement:.2} is needed ({best:?})", best.agreement(), best.beams.agreement_occluded())]
    BeamsDisagree {
        /// The best candidate by beam agreement.
        best: Candidate,
        /// [`GlobalParams::min_agreement`].
        min_agreement: f64,
    },
    /// A different place fits nearly as well.
    #[error("ambiguous: {:?} (beams agree {:.3}) and the distinct {:?} (beams agree {:.3})", best.search.pose, best.agreement(), alternative.search.pose, alternative.agreement())]
    Ambiguous {
        /// The best candidate.
        best: Candidate,
        /// The best distinct alternative.
        alternative: Candidate,
    },
    /// The refinement's quality gate rejected the best match.
    #[error("cannot localise: the best match {best:?} did not pass the refinement's quality gate: {why}")]
    RefinementRejected {
        /// The search's match.
        best: Match,
        /// The best-fitting (lowest-cost) refinement the gate rejected, where the scan fits
        /// best near the match (boxed: it holds the information matrix).
        refined: Option<Box<IcpResult>>,
        /// The gate's reason.
        why: String,
    },
    /// Refinements from nearby starts end at different poses.
    #[error("cannot localise: refining {best:?} from nearby starts ends at {refined:?} and at {other:?}")]
    RefinementInconsistent {
        /// The search's match.
        best: Match,
        /// The refinement from the search's pose.
        refined: Pose2,
        /// A refinement from a nearby start.
        other: Pose2,
    },
    /// The refinement moved far from the search's pose.
    #[error("cannot localise: refining {best:?} moved it {moved_m:.3} m and {turned_rad:.3} rad")]
    RefinementDisagrees {
        /// The search's match.
        best: Match,
        /// Distance moved (m).
        moved_m: f64,
        /// Heading change (rad).
        turned_rad: f64,
    },
}

/// How one scan's claim is decided: the beam margin and the refinement gate's inlier count,
/// both set by the scan's points ([`GlobalParams::few_points`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rule {
    /// Beam separation a claim needs over every distinct alternative (σ).
    sigmas: f64,
    /// The refinement gate's minimum of matched points.
    min_inliers: usize,
    /// The refinement gate's largest RMS as a multiple of the sensor noise.
    max_rms_to_sensor: f64,
    /// A few-point scan: every listed distinct candidate is a potential rival.
    few: bool,
    /// The refined pose must lie within this of the search's pose (m) …
    agreement_m: f64,
    /// … and turn less than this (rad).
    agreement_rad: f64,
    /// The refinement's starts come from the exact field's lattice this many cells each way.
    span_cells: f64,
    /// All beams (short ones too) must agree at least this much at the refined pose.
    min_beams: f64,
}

impl Rule {
    /// The rule of a scan with `n` (< [`GlobalParams::few_points`]) points. Its lattice peak is
    /// broad (scores in steps of 1/n; depot seed 11 scan 26, 46 points: the best lattice pose in
    /// the truth's neighbourhood lay 0.23 m and 3.2° off it), so the refinement starts from a
    /// wider lattice and may move up to half the distinct radius and a quarter of the distinct
    /// angle: the proof covers the whole neighbourhood of the search's pose (every distinct
    /// place was checked), so a refined pose inside it is no other place. Inliers: the gate's
    /// minimum becomes the scan's floor; the gate's inlier ratio, residuals and covariance stay.
    fn few(g: &GlobalParams, n: usize, gate: &Gate) -> Rule {
        let gate_min_inliers = gate.min_inliers;
        Rule {
            sigmas: g.margin_sigmas(n),
            min_inliers: gate_min_inliers.min(g.min_points),
            max_rms_to_sensor: gate.max_rms_to_sensor.min(FEW_MAX_RMS_TO_SENSOR),
            few: true,
            agreement_m: g.agreement_m.max(0.5 * g.distinct_radius_m),
            agreement_rad: g.agreement_rad.max(0.25 * g.distinct_angle_rad),
            span_cells: FEW_SPAN_CELLS,
            min_beams: g.min_agreement.max(FEW_MIN_BEAMS),
        }
    }
}

/// A few-point claim's beams must all but all agree (short beams too: no occluder is allowed
/// for). The proof covers distinct places only; inside the claim's own neighbourhood a
/// refinement can end in a wrong local minimum the gate accepts, and with few points only the
/// beams show it (depot seed 15 scan 71, 41 points: claimed 0.35 m and 4° off the truth with
/// beams 0.960, the truth's 1.000; the few-point claims that were right agreed 0.996–1.000, as
/// the true place refined does on the lab and depot datasets, ≥ 0.99).
const FEW_MIN_BEAMS: f64 = 0.99;

/// A few-point claim's residuals must stay within this multiple of the sensor noise (the gate's
/// 1.5 elsewhere). Within the claim's own neighbourhood the proof rests on the refinement, and
/// with few points a wrong local minimum fits nearly as well as the place: tracking's window
/// proof of depot seed 12 scan 143 (42 points, `localize/few_points.rs`) settled 0.15 m and 1.9°
/// off the truth at 14.8 mm RMS with beams 0.9985, just inside the gate's 15 mm, while the
/// right few-point fixes of the depot and lab benchmarks fitted 6–11 mm.
const FEW_MAX_RMS_TO_SENSOR: f64 = 1.25;

/// The lattice of a few-point scan's refinement starts spans ±4 search cells (±0.2 m at 5 cm).
const FEW_SPAN_CELLS: f64 = 4.0;

/// A pose of the search with its beam check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// The correlative match.
    pub search: Match,
    /// Its beams against the map.
    pub beams: BeamCheck,
}

impl Candidate {
    /// The beams' agreement, 0…1.
    pub fn agreement(&self) -> f64 {
        self.beams.agreement()
    }
}

/// A claimed pose.
#[derive(Debug, Clone, PartialEq)]
pub struct GlobalFix {
    /// `map_from_base`, refined.
    pub pose: Pose2,
    /// The search's match before refinement.
    pub search: Match,
    /// The sub-cell refinement, where the ICP started.
    pub sub_cell: SubCell,
    /// Beams of the refined pose against the map.
    pub beams: BeamCheck,
    /// The refinement.
    pub refined: IcpResult,
    /// The gate's verdict on it (accepted; its covariance and costs), for tracking's
    /// few-point rule (`localize/few_points.rs`).
    pub outcome: MatchOutcome,
    /// Distinct candidates checked.
    pub candidates: usize,
}

/// What one scan gave, with the search's effort.
#[derive(Debug, Clone, PartialEq)]
pub struct GlobalOutcome {
    /// The fix, or why there is none.
    pub result: Result<GlobalFix, NotLocalized>,
    /// The best search's statistics (`None` when no search ran).
    pub stats: Option<SearchStats>,
}

/// The search's view of one pose ([`GlobalLocalizer::diagnose`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diagnosis {
    /// Filtered points of the scan.
    pub points: usize,
    /// Points left for the search after thinning.
    pub search_points: usize,
    /// The search's score at the pose (0…1).
    pub score: f64,
    /// The robot may stand there (the search only returns such poses).
    pub free: bool,
    /// The beams at the pose.
    pub beams: BeamCheck,
}

/// Input global localisation cannot work with at all.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GlobalError {
    /// The map or a parameter is unusable for the search.
    #[error("cannot localise on this map: {0}")]
    Map(#[from] CorrelativeError),
    /// The scan or the refinement's input is unusable.
    #[error("cannot localise: {0}")]
    Localize(#[from] LocalizeError),
}

/// Global localisation on one map.
#[derive(Debug)]
pub struct GlobalLocalizer {
    map: OccupancyGrid,
    matcher: CorrelativeMatcher,
    field: DistanceField,
    refiner: Localizer,
    params: LocalizeParams,
    base_from_laser: Pose2,
    global: GlobalParams,
}

impl GlobalLocalizer {
    /// Precomputes the search grid and the refinement's map cloud (once per map).
    pub fn new(map: &OccupancyGrid, params: LocalizeParams, base_from_laser: Pose2, global: GlobalParams) -> Result<GlobalLocalizer, GlobalError> {
        check_params(&global)?;
        let matcher = CorrelativeMatcher::new(MatchGrid::from_occupancy(map, &global.grid)?, global.depth);
        let refiner = Localizer::new(map_cloud(map)?, refinement::claim_params(&params), base_from_laser);
        let field = DistanceField::from_occupancy(map, FIELD_CAP_M);
        Ok(GlobalLocalizer { map: map.clone(), matcher, field, refiner, params, base_from_laser, global })
    }

    /// The matcher (map building and tests reuse it).
    pub fn matcher(&self) -> &CorrelativeMatcher {
        &self.matcher
    }

    /// Searches the whole map for the scan `ranges` (m, raw) with `geometry`.
    pub fn localize(&mut self, ranges: &[f64], geometry: &ScanGeometry) -> Result<GlobalOutcome, GlobalError> {
        let window = SearchWindow::whole_map(self.matcher.grid());
        self.localize_in(ranges, geometry, &window)
    }

    /// As [`GlobalLocalizer::localize`] within `window` (an operator's hint narrows the search).
    pub fn localize_in(&mut self, ranges: &[f64], geometry: &ScanGeometry, window: &SearchWindow) -> Result<GlobalOutcome, GlobalError> {
        let g = self.global;
        let points_in_base = filtered_points(ranges, geometry, &self.base_from_laser, &self.params.filters)?;
        // The refinement's gate needs `min_inliers` matched points: a scan with fewer can only be
        // refused after the whole search, so it is refused now, with the number.
        let n = points_in_base.len();
        if n < g.min_points {
            return Ok(GlobalOutcome { result: Err(NotLocalized::TooFewPoints { points: n, needed: g.min_points }), stats: None });
        }
        // Under `few_points` the claim needs a proof (`GlobalParams::few_points`): a longer list
        // of distinct places, complete (not full), and a wider beam margin over all of them.
        let few = n < g.few_points;
        let rule = if few { Rule::few(&g, n, &self.params.gate) } else { Rule { sigmas: g.ambiguity_sigmas, min_inliers: self.params.gate.min_inliers, max_rms_to_sensor: self.params.gate.max_rms_to_sensor, few, agreement_m: g.agreement_m, agreement_rad: g.agreement_rad, span_cells: 1.0, min_beams: g.min_agreement } };
        let sparse = one_per_cell(&points_in_base, g.search_spacing_m.max(self.matcher.grid().resolution()));
        let (count, within) = if few { (g.few_candidates, g.few_candidate_within) } else { (g.candidates, g.candidate_within) };
        let distinct = Distinct { count, within, radius_m: g.distinct_radius_m, angle_rad: g.distinct_angle_rad };
        let search_start = std::time::Instant::now();
        let (matches, stats) = self.matcher.distinct_best(&sparse, window, g.min_score, &distinct)?;
        if matches.is_empty() {
            return Ok(GlobalOutcome { result: Err(NotLocalized::NoMatch { min_score: g.min_score }), stats: Some(stats) });
        }
        if few && matches.len() >= count {
            return Ok(GlobalOutcome { result: Err(NotLocalized::TooManyPlaces { points: n, places: matches.len() }), stats: Some(stats) });
        }
        let beams_start = std::time::Instant::now();
        let mut candidates: Vec<Candidate> = matches.iter().map(|m| Candidate { search: *m, beams: self.beams(m.pose, ranges, geometry) }).collect();
        candidates.sort_by(|a, b| b.agreement().total_cmp(&a.agreement()));
        let best = candidates[0];
        for c in &candidates {
            tracing::trace!(x = c.search.pose.x, y = c.search.pose.y, theta = c.search.pose.theta, score = c.search.score, agreement = c.agreement(), sigmas = separation(&best.beams, &c.beams), "global candidate");
        }
        if best.agreement() < g.min_agreement {
            return Ok(GlobalOutcome { result: Err(NotLocalized::BeamsDisagree { best, min_agreement: g.min_agreement }), stats: Some(stats) });
        }
        let refine_start = std::time::Instant::now();
        let result = self.settle(&points_in_base, &candidates, ranges, geometry, stats.angle_step_rad, &rule);
        let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
        tracing::trace!(target: "perception::global::timing", search_ms = ms(beams_start - search_start), beams_ms = ms(refine_start - beams_start), refine_ms = ms(refine_start.elapsed()), "global timing");
        Ok(GlobalOutcome { result, stats: Some(stats) })
    }

    fn max_range(&self, geometry: &ScanGeometry) -> f64 {
        let configured = self.params.filters.max_range_m;
        if geometry.max_range > 0.0 {
            configured.min(geometry.max_range)
        } else {
            configured
        }
    }

    /// The beams of the scan `ranges` (m, raw) against the map seen from `pose` (`map_from_base`):
    /// how a tracked pose compares with a global fix on the same scan.
    pub fn beams_at(&self, pose: Pose2, ranges: &[f64], geometry: &ScanGeometry) -> BeamCheck {
        self.beams(pose, ranges, geometry)
    }

    /// What the search sees of the scan `ranges` at `pose` (`map_from_base`): the points it
    /// scores, their score there, whether the robot may stand there, and the beams. Benchmarks
    /// ask this at the truth to tell a search that missed from a refinement that failed.
    pub fn diagnose(&self, pose: Pose2, ranges: &[f64], geometry: &ScanGeometry) -> Result<Diagnosis, GlobalError> {
        let points = filtered_points(ranges, geometry, &self.base_from_laser, &self.params.filters)?;
        let sparse = one_per_cell(&points, self.global.search_spacing_m.max(self.matcher.grid().resolution()));
        let (ix, iy) = self.matcher.grid().cell_of(pose.x, pose.y);
        Ok(Diagnosis { points: points.len(), search_points: sparse.len(), score: self.matcher.score(&sparse, pose), free: self.matcher.grid().is_free(ix, iy), beams: self.beams(pose, ranges, geometry) })
    }

    /// The ambiguity threshold: disagreeing-beam counts this many standard deviations apart are
    /// a real difference ([`GlobalParams::ambiguity_sigmas`]).
    pub fn params(&self) -> &GlobalParams {
        &self.global
    }

    fn beams(&self, pose: Pose2, ranges: &[f64], geometry: &ScanGeometry) -> BeamCheck {
        check_beams(&self.map, pose.compose(&self.base_from_laser), ranges, geometry, self.max_range(geometry), self.global.beam_tolerance_m)
    }
}

/// How much worse `other` explains the scan than `best`, in standard deviations: the
/// disagreeing-beam counts' difference over √(sum + 1), the difference of two Poisson counts.
/// Below [`GlobalParams::ambiguity_sigmas`] the two poses are not told apart.
pub fn separation(best: &BeamCheck, other: &BeamCheck) -> f64 {
    let disagreeing = |b: &BeamCheck| b.considered.saturating_sub(b.agreeing) as f64;
    (disagreeing(other) - disagreeing(best)) / (disagreeing(other) + disagreeing(best) + 1.0).sqrt()
}

/// One point per search cell (in `base`): near walls the URG gives several beams per cell, far
/// ones one per several cells; without this the near wall outvotes the room (Cartographer
/// filters the same way before its search, its `adaptive_voxel_filter`).
pub fn one_per_cell(points_in_base: &[[f64; 2]], cell_m: f64) -> Vec<[f64; 2]> {
    let mut seen = HashSet::with_capacity(points_in_base.len());
    points_in_base.iter().copied().filter(|p| seen.insert(((p[0] / cell_m).floor() as i64, (p[1] / cell_m).floor() as i64))).collect()
}
