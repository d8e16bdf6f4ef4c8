//! The claim's refinement (issue 13): sub-cell on the distance field, then the shared ICP and
//! quality gate of [`crate::localize::refine()`] (issue 18: residuals, inliers, degeneracy,
//! covariance, a restart along the weakest direction), from several starts; and how look-alike
//! candidates are told apart by refining each.

use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

use super::{basin, separation, Candidate, GlobalFix, GlobalLocalizer, NotLocalized, Rule};
use crate::correlative::{Match, SubCell};
use crate::localize::{refine, LocalizeParams, MatchOutcome, ScanGeometry};

/// Points farther than this from a wall do not pull the sub-cell refinement (m).
const FIELD_INLIER_M: f64 = 0.15;
/// At most this many look-alike candidates (beams within the ambiguity margin of the best) are
/// refined to tell them apart …
const MAX_CONTENDERS: usize = 4;
/// A candidate is a look-alike when its beams at the search's pose come within this multiple
/// of the rule's margin of the best's: at a lattice pose (up to half a cell and half an angle
/// step off its place) the beams are blunt, and refined they sharpen for the true place and a
/// twin alike (depot seed 17 scan 94: a twin 4.9 m along a shelf row at 0.982, the truth at
/// 0.947, 3.4 σ behind; both 1.000 refined) …
const CONTENDER_WIDEN: f64 = 2.0;
/// … and, when the gate rejects all of them, further candidates are refined one at a time up to
/// this many in all: at the search's cell and angle step the true place's beams can trail a
/// look-alike's by more than the margin (depot: 0.897 against 0.952 at 0.7° off), and refined
/// it is the clear winner.
const MAX_REFINED: usize = 6;

/// The refinements of one search match, the accepted ones best (lowest cost) first.
pub(super) struct Polished {
    sub_cell: SubCell,
    accepted: Vec<MatchOutcome>,
    /// The lowest-cost refinement, accepted or not: how well the scan fits here at best, and,
    /// when none was accepted, the one reported (the gate's verdict on the pose nearest a fit).
    fittest: MatchOutcome,
}

/// A refined contender: its beams at the refined pose (at the search's pose if the gate rejected
/// every refinement), and its refinements.
struct Settled {
    candidate: Candidate,
    origin: Match,
    polished: Polished,
}

impl GlobalLocalizer {
    /// The gated ICP from the sub-cell pose, from the search's pose and from the search's pose one
    /// map cell off each way. On a 5 cm grid the ICP has a local minimum per cell step of a wall
    /// (thesis §6.6; on the depot those settled 4–12 cm off with 15–23 mm RMS, which the gate
    /// rightly rejects), so a start within a cell of the truth is needed: one of these is.
    fn polish(&self, points_in_base: &[[f64; 2]], search: Pose2, angle_step_rad: f64, rule: &Rule) -> Polished {
        let p = self.refiner.params();
        let gate = crate::localize::Gate { min_inliers: rule.min_inliers, max_rms_to_sensor: rule.max_rms_to_sensor, ..p.gate };
        let sub_cell = self.field.refine(points_in_base, search, FIELD_INLIER_M, 30);
        let cell = self.map.resolution;
        let offsets = [(0.0, 0.0), (cell, 0.0), (-cell, 0.0), (0.0, cell), (0.0, -cell)];
        // The basins of the lattice around the search's pose on the exact field (`basin.rs`):
        // the search's pose can lie a cell and more than half an angle step off the truth.
        let basins = basin::starts(&self.field, points_in_base, search, self.matcher.grid().resolution(), angle_step_rad, rule.span_cells, FIELD_INLIER_M, 30);
        let starts = offsets.map(|(dx, dy)| Pose2::new(search.x + dx, search.y + dy, search.theta)).into_iter().chain(basins.iter().map(|b| b.pose));
        let first = refine(self.refiner.map(), points_in_base, sub_cell.pose, &p.icp, p.metric, &gate);
        tracing::trace!(x = first.pose.x, y = first.pose.y, theta = first.pose.theta, cost = first.cost, rms_m = first.icp.rms_m, rejection = ?first.rejection, "global refinement sub-cell");
        let mut fittest = first;
        let mut accepted: Vec<MatchOutcome> = Some(first).into_iter().filter(MatchOutcome::accepted).collect();
        for start in starts {
            let outcome = refine(self.refiner.map(), points_in_base, start, &p.icp, p.metric, &gate);
            tracing::trace!(x = outcome.pose.x, y = outcome.pose.y, theta = outcome.pose.theta, cost = outcome.cost, rms_m = outcome.icp.rms_m, rejection = ?outcome.rejection, "global refinement start");
            if outcome.cost < fittest.cost {
                fittest = outcome;
            }
            if outcome.accepted() {
                accepted.push(outcome);
            }
        }
        accepted.sort_by(|a, b| a.cost.total_cmp(&b.cost));
        Polished { sub_cell, accepted, fittest }
    }

    /// The gate's own test for two ICP solutions (issue 18, `Gate::ambiguity_cost_ratio`): a
    /// solution whose cost is at least this multiple of another's explains the scan clearly worse.
    fn cost_ratio(&self) -> f64 {
        self.refiner.params().gate.ambiguity_cost_ratio
    }

    /// Claims the search match `best` with its refinements: the lowest-cost accepted refinement,
    /// which every other accepted one that fits about as well must agree with (a pose that depends
    /// on its start is a local minimum, not the place) and which must land where the search said.
    /// An accepted refinement elsewhere with a cost of at least the gate's ambiguity ratio times
    /// the chosen one's is a worse local minimum (a wall one cell off), not a rival.
    fn claim(&self, best: Match, polished: Polished, ranges: &[f64], geometry: &ScanGeometry, candidates: usize, rule: &Rule) -> Result<GlobalFix, NotLocalized> {
        let Some((lowest, others)) = polished.accepted.split_first() else {
            let fittest = polished.fittest;
            let why = fittest.rejection.map(|r| r.to_string()).unwrap_or_default();
            return Err(NotLocalized::RefinementRejected { best, refined: Some(Box::new(fittest.icp)), why });
        };
        let chosen = self.tell_minima_apart(best, lowest, others, ranges, geometry, rule)?;
        let refined = chosen.icp;
        let moved_m = refined.pose.distance_to(&best.pose);
        let turned_rad = wrap_angle(refined.pose.theta - best.pose.theta).abs();
        if moved_m > rule.agreement_m || turned_rad > rule.agreement_rad {
            return Err(NotLocalized::RefinementDisagrees { best, moved_m, turned_rad });
        }
        let beams = self.beams(refined.pose, ranges, geometry);
        // Short beams are neutral at the refined pose (occluders), but the beams on walls must
        // still reach the search's `min_agreement`: a claim rests on what the map explains.
        if beams.agreement_occluded() < self.global.min_fix_agreement || beams.agreement() < rule.min_beams {
            let best = Candidate { search: Match { pose: refined.pose, score: best.score }, beams };
            return Err(NotLocalized::BeamsDisagree { best, min_agreement: self.global.min_fix_agreement.max(rule.min_beams) });
        }
        Ok(GlobalFix { pose: refined.pose, search: best, sub_cell: polished.sub_cell, beams, refined, outcome: *chosen, candidates })
    }

    /// The accepted refinement to claim among `lowest` and the `others` (costlier): `lowest`,
    /// unless another that fits about as well (cost below the gate's ambiguity ratio times the
    /// lowest) lies elsewhere. Two such ICP minima (along a shelf row, a wall one cell off) are
    /// two answers of the scan's points; the beams decide between them as between the search's
    /// candidates ([`Self::settle`]): the minimum whose beams beat every other's by the rule's
    /// margin is claimed, otherwise the pose depends on its start and nothing is claimed
    /// (depot seed 16 scan 196: minima 10 cm apart, the truth's beams 1.000).
    fn tell_minima_apart<'a>(&self, best: Match, lowest: &'a MatchOutcome, others: &'a [MatchOutcome], ranges: &[f64], geometry: &ScanGeometry, rule: &Rule) -> Result<&'a MatchOutcome, NotLocalized> {
        let fits = |o: &&MatchOutcome| o.cost < self.cost_ratio() * lowest.cost;
        // One representative per distinct pose, the lowest-cost refinement of each.
        let mut minima: Vec<&MatchOutcome> = Vec::new();
        for o in std::iter::once(lowest).chain(others).filter(fits) {
            if minima.iter().all(|m| m.pose.distance_to(&o.pose) > self.global.refine_consistency_m) {
                minima.push(o);
            }
        }
        if minima.len() == 1 {
            return Ok(lowest);
        }
        let mut judged: Vec<(&MatchOutcome, super::BeamCheck)> = minima.into_iter().map(|o| (o, self.beams(o.pose, ranges, geometry))).collect();
        judged.sort_by(|a, b| b.1.agreement().total_cmp(&a.1.agreement()));
        let (winner, beams) = judged[0];
        for (other, other_beams) in &judged[1..] {
            let sigmas = separation(&beams, other_beams);
            tracing::trace!(x = other.pose.x, y = other.pose.y, theta = other.pose.theta, agreement = other_beams.agreement(), winner_agreement = beams.agreement(), sigmas, "global refinement minima");
            if sigmas < rule.sigmas {
                return Err(NotLocalized::RefinementInconsistent { best, refined: winner.pose, other: other.pose });
            }
        }
        Ok(winner)
    }

    fn settle_one(&self, points_in_base: &[[f64; 2]], c: &Candidate, ranges: &[f64], geometry: &ScanGeometry, angle_step_rad: f64, rule: &Rule) -> Settled {
        let polished = self.polish(points_in_base, c.search.pose, angle_step_rad, rule);
        let candidate = match polished.accepted.first() {
            Some(outcome) => Candidate { search: Match { pose: outcome.pose, score: c.search.score }, beams: self.beams(outcome.pose, ranges, geometry) },
            None => *c,
        };
        Settled { candidate, origin: c.search, polished }
    }

    /// Decides among `candidates` (sorted by beam agreement, best first): the look-alikes, whose
    /// beams at the search's cell and angle step are not told apart from the best's, are each
    /// refined and their beams checked again at the refined pose, where the true place sharpens
    /// and a twin does not (if the gate rejects them all, the next candidates are refined, up to
    /// [`MAX_REFINED`]). The winner is the refined candidate with the best beams, claimed if no
    /// distinct candidate comes within the ambiguity margin of it. A distinct candidate the gate
    /// accepted too must come close on both counts: its beams, and its best ICP cost below the
    /// gate's ambiguity ratio times the winner's (beams of a 5.6 m scan in a large hall are
    /// mostly "no return" and agree at a mirrored place too; the residuals of the scan's points
    /// do not). A candidate whose refinements the gate rejected keeps its search-pose beams and
    /// is judged by them alone: a true place the ICP could not settle still makes a look-alike
    /// ambiguous (depot scan 52 of seed 11: the search missed the truth, and two wrong places,
    /// one gated, agreed 1.000 and 0.987).
    ///
    /// A few-point scan ([`Rule::few`]) is claimed only if, besides, no listed distinct
    /// candidate left unrefined comes within the margin of the winner's beams: its list is
    /// complete, so this covers every distinct place that scores near the best.
    pub(super) fn settle(&self, points_in_base: &[[f64; 2]], candidates: &[Candidate], ranges: &[f64], geometry: &ScanGeometry, angle_step_rad: f64, rule: &Rule) -> Result<GlobalFix, NotLocalized> {
        let g = self.global;
        let best = candidates[0];
        let contenders = candidates.iter().filter(|c| separation(&best.beams, &c.beams) < CONTENDER_WIDEN * rule.sigmas).take(MAX_CONTENDERS).count().max(1);
        let mut settled: Vec<Settled> = candidates[..contenders].iter().map(|c| self.settle_one(points_in_base, c, ranges, geometry, angle_step_rad, rule)).collect();
        for c in candidates[contenders..].iter().take(MAX_REFINED.saturating_sub(contenders)) {
            if settled.iter().any(|s| !s.polished.accepted.is_empty()) || c.agreement() < g.min_agreement {
                break;
            }
            settled.push(self.settle_one(points_in_base, c, ranges, geometry, angle_step_rad, rule));
        }
        if settled.len() == 1 {
            let only = settled.remove(0);
            self.no_unrefined_rival(&only.candidate, candidates, rule)?;
            return self.claim(only.origin, only.polished, ranges, geometry, candidates.len(), rule);
        }
        settled.sort_by(|a, b| b.candidate.agreement().total_cmp(&a.candidate.agreement()));
        let Some(at) = settled.iter().position(|s| !s.polished.accepted.is_empty()) else {
            // Reported: the best-fitting refinement of all, with the gate's reason.
            let fittest = settled.iter().map(|s| s.polished.fittest).min_by(|a, b| a.cost.total_cmp(&b.cost));
            let why = format!("the gate rejected all {} look-alike candidates; the best-fitting refinement: {}", settled.len(), fittest.and_then(|o| o.rejection).map(|r| r.to_string()).unwrap_or_default());
            return Err(NotLocalized::RefinementRejected { best: best.search, refined: fittest.map(|o| Box::new(o.icp)), why });
        };
        let winner = settled.swap_remove(at);
        if winner.candidate.agreement() < g.min_agreement {
            return Err(NotLocalized::BeamsDisagree { best: winner.candidate, min_agreement: g.min_agreement });
        }
        // The winner's claimed cost, not its best attempt's: the stricter comparison.
        let (w, cost) = (winner.candidate, winner.polished.accepted.first().map_or(f64::INFINITY, |o| o.cost));
        let distinct = |c: &Candidate| c.search.pose.distance_to(&w.search.pose) > g.distinct_radius_m || wrap_angle(c.search.pose.theta - w.search.pose.theta).abs() > g.distinct_angle_rad;
        let rival = |s: &&Settled| distinct(&s.candidate) && separation(&w.beams, &s.candidate.beams) < rule.sigmas && (s.polished.accepted.is_empty() || s.polished.fittest.cost < self.cost_ratio() * cost);
        if let Some(alternative) = settled.iter().find(rival) {
            return Err(NotLocalized::Ambiguous { best: w, alternative: alternative.candidate });
        }
        self.no_unrefined_rival(&w, candidates, rule)?;
        self.claim(winner.origin, winner.polished, ranges, geometry, candidates.len(), rule)
    }

    /// For a few-point scan: every listed candidate distinct from `winner` (refined or not, by
    /// its search-pose beams) must stand `rule.sigmas` behind the winner's beams.
    fn no_unrefined_rival(&self, winner: &Candidate, candidates: &[Candidate], rule: &Rule) -> Result<(), NotLocalized> {
        if !rule.few {
            return Ok(());
        }
        let g = self.global;
        let w = winner.search.pose;
        let distinct = |c: &Candidate| c.search.pose.distance_to(&w) > g.distinct_radius_m || wrap_angle(c.search.pose.theta - w.theta).abs() > g.distinct_angle_rad;
        match candidates.iter().find(|c| distinct(c) && separation(&winner.beams, &c.beams) < rule.sigmas) {
            Some(alternative) => Err(NotLocalized::Ambiguous { best: *winner, alternative: *alternative }),
            None => Ok(()),
        }
    }
}

/// A global claim promises a pose within 5 cm and 2° of the truth, which tracking then refines
/// (issue 13, "success"); its gate is derived from that promise rather than copied from the
/// tracking gate, which guards a 1 kHz controller's every correction:
/// - a solution is "distinct" only beyond half the promise ([`CLAIM_DISTINCT_M`], 1°): two ICP
///   solutions closer than that are neighbours, either within the promise of a truth near the
///   other (issue: "a different place, not a neighbour of the best"; depot seed 11 scan 90
///   was refused for a restart 2.4 cm away, both within 5 cm of the truth);
/// - the pose's standard deviation may reach a tenth of the promise ([`CLAIM_MAX_SD_M`]):
///   still ten sigmas inside it (seed 11 scan 1 was refused at 4.1 mm against tracking's 4.0).
///
/// Every other test (residuals, inliers, degeneracy, cost against the guess) stays as tracking's.
pub(super) fn claim_params(params: &LocalizeParams) -> LocalizeParams {
    let mut claim = params.clone();
    claim.gate.distinct_m = claim.gate.distinct_m.max(CLAIM_DISTINCT_M);
    claim.gate.distinct_rad = claim.gate.distinct_rad.max(CLAIM_DISTINCT_RAD);
    claim.gate.max_sd_m = claim.gate.max_sd_m.max(CLAIM_MAX_SD_M);
    claim
}

/// Half the claim's 5 cm promise (m) …
const CLAIM_DISTINCT_M: f64 = 0.025;
/// … and half its 2° (rad).
const CLAIM_DISTINCT_RAD: f64 = 0.017_453_292_519_943_295;
/// A tenth of the promise (m).
const CLAIM_MAX_SD_M: f64 = 0.005;
