//! The global search's tuning (issue 13) and its validation.

use crate::correlative::{CorrelativeError, GridParams};

/// Tuning of the global search. Defaults are set from the lab and Nav2 depot maps (issue 13).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalParams {
    /// The search grid.
    pub grid: GridParams,
    /// Pyramid levels (7 at 5 cm: blocks up to 3.2 m, as Cartographer).
    pub depth: usize,
    /// Lowest mean likelihood a candidate may have.
    pub min_score: f64,
    /// At most this many distinct candidates are checked beam by beam …
    pub candidates: usize,
    /// … each scoring at least this fraction of the best.
    pub candidate_within: f64,
    /// The claimed candidate's beams must agree at least this much (0…1) …
    pub min_agreement: f64,
    /// … and at least this much at the refined pose (0…1), short beams neutral
    /// ([`BeamCheck::agreement_occluded`]; the beams on walls must still reach `min_agreement`):
    /// the true place refined agrees ≥ 0.99 on the lab and depot datasets; the wrong claims the
    /// ICP gate let through (a 90° turn in the lab) agreed 0.88–0.90.
    pub min_fix_agreement: f64,
    /// A distinct candidate is an ambiguity unless its disagreeing beams outnumber the best's by
    /// this many standard deviations: (n_alt − n_best) / √(n_alt + n_best + 1), the count
    /// difference of two Poisson counts.
    pub ambiguity_sigmas: f64,
    /// Points fed to the search are thinned to one per square of this side (m).
    pub search_spacing_m: f64,
    /// The refinement is repeated from starts this far off the search's pose (m) …
    pub refine_spread_m: f64,
    /// … and all accepted results must lie within this of the first (m): a refinement that
    /// depends on its start has found a local minimum, not the place.
    pub refine_consistency_m: f64,
    /// A beam agrees when within this of the map's first wall (m).
    pub beam_tolerance_m: f64,
    /// Poses farther than this from the best are distinct places (m)…
    pub distinct_radius_m: f64,
    /// … and so are poses turned by more than this (rad).
    pub distinct_angle_rad: f64,
    /// Fewer filtered points than this: cannot localise ("almost no valid beams").
    pub min_points: usize,
    /// A scan with fewer filtered points than this (but at least `min_points`) is claimed only
    /// with a proof that no distinct place fits it as well (issue 13: "claims a pose only when
    /// the best score clearly beats the best distinct alternative"): with few points many places
    /// of a warehouse put them all on walls (depot seed 11: every scan under 31 points had a
    /// far place whose beams agreed 0.99–1.00), so the search's score cannot tell them apart and
    /// only the beams (mostly "no return": a place is wrong where the map has a wall in range)
    /// can, over a list of places that is complete.
    pub few_points: usize,
    /// For such a scan the search lists up to this many distinct places …
    pub few_candidates: usize,
    /// … each scoring at least this fraction of the best, and refuses the scan when the list is
    /// full: a full list may have left out a place as good as the claim.
    pub few_candidate_within: f64,
    /// The refined pose must lie within this of the search's pose (m) …
    pub agreement_m: f64,
    /// … and turn less than this (rad).
    pub agreement_rad: f64,
}

impl Default for GlobalParams {
    fn default() -> GlobalParams {
        GlobalParams {
            grid: GridParams::default(),
            depth: 7,
            min_score: 0.5,
            candidates: 16,
            candidate_within: 0.88,
            min_agreement: 0.8,
            min_fix_agreement: 0.95,
            ambiguity_sigmas: 3.0,
            search_spacing_m: 0.1,
            refine_spread_m: 0.02,
            refine_consistency_m: 0.04,
            beam_tolerance_m: 0.15,
            distinct_radius_m: 0.5,
            distinct_angle_rad: 20f64.to_radians(),
            min_points: 20,
            few_points: 50,
            few_candidates: 320,
            few_candidate_within: 0.8,
            agreement_m: 0.15,
            agreement_rad: 3f64.to_radians(),
        }
    }
}

impl GlobalParams {
    /// The beam separation (standard deviations, [`super::separation`]) a claim needs over every
    /// distinct alternative of a scan with `points` filtered points: `ambiguity_sigmas`, and
    /// for a scan under `few_points` that times √(few_points / points). Why it grows: the
    /// search's score of n points and the ICP's residuals, which back the beams on a full scan
    /// (a look-alike's cost is checked against the claim's), carry evidence that shrinks as √n;
    /// the beams then decide alone and must make up for it (seed 11's unique 45–46-point scans
    /// stood 4.1–4.6σ clear of the best distinct place, its look-alikes 0.7–2.5σ).
    pub fn margin_sigmas(&self, points: usize) -> f64 {
        if points >= self.few_points || points == 0 {
            self.ambiguity_sigmas
        } else {
            self.ambiguity_sigmas * (self.few_points as f64 / points as f64).sqrt()
        }
    }
}

pub(super) fn check_params(g: &GlobalParams) -> Result<(), CorrelativeError> {
    let bad = |name: &'static str, reason: String| Err(CorrelativeError::BadParameter { name, reason });
    if !(1..=12).contains(&g.depth) {
        return bad("depth", format!("{} is not in 1…12", g.depth));
    }
    if !(g.min_score.is_finite() && (0.0..=1.0).contains(&g.min_score)) {
        return bad("min_score", format!("{} is not in 0…1", g.min_score));
    }
    if g.few_candidates == 0 {
        return bad("few_candidates", "must be ≥ 1".into());
    }
    for (name, v) in [("candidate_within", g.candidate_within), ("few_candidate_within", g.few_candidate_within), ("min_agreement", g.min_agreement), ("min_fix_agreement", g.min_fix_agreement)] {
        if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
            return bad(name, format!("{v} is not in 0…1"));
        }
    }
    if g.candidates == 0 {
        return bad("candidates", "must be ≥ 1".into());
    }
    for (name, v) in [
        ("ambiguity_sigmas", g.ambiguity_sigmas),
        ("search_spacing_m", g.search_spacing_m),
        ("refine_spread_m", g.refine_spread_m),
        ("refine_consistency_m", g.refine_consistency_m),
        ("beam_tolerance_m", g.beam_tolerance_m), ("distinct_radius_m", g.distinct_radius_m), ("distinct_angle_rad", g.distinct_angle_rad), ("agreement_m", g.agreement_m), ("agreement_rad", g.agreement_rad)] {
        if !(v.is_finite() && v >= 0.0) {
            return bad(name, format!("{v} is not a finite, non-negative number"));
        }
    }
    Ok(())
}

