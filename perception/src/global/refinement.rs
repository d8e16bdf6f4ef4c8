//! The claim's refinement (issue 13): sub-cell on the distance field, then the shared ICP and
//! quality gate of [`crate::localize::refine()`] (issue 18: residuals, inliers, degeneracy,
//! covariance, a restart along the weakest direction), from several starts; and how look-alike
//! candidates are told apart by refining each.

use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

use super::{Candidate, GlobalError, GlobalFix, GlobalLocalizer, NotLocalized};
use crate::correlative::{Match, SubCell};
use crate::localize::{refine, MatchOutcome, ScanGeometry};

/// Points farther than this from a wall do not pull the sub-cell refinement (m).
const FIELD_INLIER_M: f64 = 0.15;

/// The accepted refinements of one search match, best (lowest cost) first.
struct Polished {
    sub_cell: SubCell,
    accepted: Vec<MatchOutcome>,
    /// The refinement from the sub-cell start, kept to report why when none was accepted.
    first: MatchOutcome,
}

impl GlobalLocalizer {
    /// The gated ICP from the sub-cell pose, from the search's pose and from the search's pose one
    /// map cell off each way. On a 5 cm grid the ICP has a local minimum per cell step of a wall
    /// (thesis §6.6; on the depot those settled 4–12 cm off with 15–23 mm RMS, which the gate
    /// rightly rejects), so a start within a cell of the truth is needed: one of these is.
    fn polish(&self, points_in_base: &[[f64; 2]], search: Pose2) -> Polished {
        let p = self.refiner.params();
        let sub_cell = self.field.refine(points_in_base, search, FIELD_INLIER_M, 30);
        let cell = self.map.resolution;
        let starts = [(0.0, 0.0), (cell, 0.0), (-cell, 0.0), (0.0, cell), (0.0, -cell)].map(|(dx, dy)| Pose2::new(search.x + dx, search.y + dy, search.theta));
        let first = refine(self.refiner.map(), points_in_base, sub_cell.pose, &p.icp, p.metric, &p.gate);
        let mut accepted: Vec<MatchOutcome> = Some(first).into_iter().filter(MatchOutcome::accepted).collect();
        for start in starts {
            let outcome = refine(self.refiner.map(), points_in_base, start, &p.icp, p.metric, &p.gate);
            if outcome.accepted() {
                accepted.push(outcome);
            }
        }
        accepted.sort_by(|a, b| a.cost.total_cmp(&b.cost));
        Polished { sub_cell, accepted, first }
    }

    /// Refines the claimed search match `best`: the lowest-cost accepted refinement, which every
    /// other accepted one must agree with (a pose that depends on its start is a local minimum,
    /// not the place) and which must land where the search said.
    pub(super) fn refine(&mut self, points_in_base: Vec<[f64; 2]>, best: Match, ranges: &[f64], geometry: &ScanGeometry, candidates: usize) -> Result<Result<GlobalFix, NotLocalized>, GlobalError> {
        let polished = self.polish(&points_in_base, best.pose);
        let Some(chosen) = polished.accepted.first() else {
            let first = polished.first;
            let why = first.rejection.map(|r| r.to_string()).unwrap_or_default();
            return Ok(Err(NotLocalized::RefinementRejected { best, refined: Some(Box::new(first.icp)), why }));
        };
        if let Some(other) = polished.accepted.iter().find(|o| o.pose.distance_to(&chosen.pose) > self.global.refine_consistency_m) {
            return Ok(Err(NotLocalized::RefinementInconsistent { best, refined: chosen.pose, other: other.pose }));
        }
        let refined = chosen.icp;
        let moved_m = refined.pose.distance_to(&best.pose);
        let turned_rad = wrap_angle(refined.pose.theta - best.pose.theta).abs();
        if moved_m > self.global.agreement_m || turned_rad > self.global.agreement_rad {
            return Ok(Err(NotLocalized::RefinementDisagrees { best, moved_m, turned_rad }));
        }
        let beams = self.beams(refined.pose, ranges, geometry);
        if beams.agreement() < self.global.min_fix_agreement {
            let best = Candidate { search: Match { pose: refined.pose, score: best.score }, beams };
            return Ok(Err(NotLocalized::BeamsDisagree { best, min_agreement: self.global.min_fix_agreement }));
        }
        Ok(Ok(GlobalFix { pose: refined.pose, search: best, sub_cell: polished.sub_cell, beams, refined, candidates }))
    }

    /// Several distinct candidates whose beams, at the search's cell and angle step, are not told
    /// apart: each is refined and its beams checked again at the refined pose, where the true
    /// place sharpens and a twin does not. The winner is the refined candidate with the best
    /// beams, if no other distinct contender comes within the ambiguity margin of it; a contender
    /// whose refinement the gate rejects keeps its search-pose beams, so a true place the ICP
    /// could not settle still makes a look-alike ambiguous. Returns the winner's search match.
    pub(super) fn settle(&self, points_in_base: &[[f64; 2]], contenders: &[Candidate], ranges: &[f64], geometry: &ScanGeometry) -> Result<Match, NotLocalized> {
        let g = self.global;
        let mut settled: Vec<(Candidate, Option<Match>)> = contenders
            .iter()
            .map(|c| match self.polish(points_in_base, c.search.pose).accepted.first() {
                Some(outcome) => (Candidate { search: Match { pose: outcome.pose, score: c.search.score }, beams: self.beams(outcome.pose, ranges, geometry) }, Some(c.search)),
                None => (*c, None),
            })
            .collect();
        settled.sort_by(|a, b| b.0.agreement().total_cmp(&a.0.agreement()));
        let Some((winner, origin)) = settled.iter().find_map(|(c, origin)| origin.map(|o| (*c, o))) else {
            return Err(NotLocalized::RefinementRejected { best: contenders[0].search, refined: None, why: format!("the gate rejected all {} look-alike candidates", contenders.len()) });
        };
        if winner.agreement() < g.min_agreement {
            return Err(NotLocalized::BeamsDisagree { best: winner, min_agreement: g.min_agreement });
        }
        let distinct = |c: &Candidate| c.search.pose.distance_to(&winner.search.pose) > g.distinct_radius_m || wrap_angle(c.search.pose.theta - winner.search.pose.theta).abs() > g.distinct_angle_rad;
        if let Some((alternative, _)) = settled.iter().find(|(c, _)| distinct(c) && separation_below(&winner, c, g.ambiguity_sigmas)) {
            return Err(NotLocalized::Ambiguous { best: winner, alternative: *alternative });
        }
        Ok(origin)
    }
}

fn separation_below(best: &Candidate, other: &Candidate, sigmas: f64) -> bool {
    super::separation(&best.beams, &other.beams) < sigmas
}
