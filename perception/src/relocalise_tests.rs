//! The mode machine of [`super::Recovery`], without threads: every path between tracking,
//! lost, searching and confirming.

use super::*;
use crate::correlative::Match;
use crate::correlative::SubCell;
use crate::localize::IcpResult;

fn stamp(ms: u64) -> Stamp {
    Stamp::from_nanos(ms * 1_000_000)
}

fn beams(considered: usize, agreeing: usize) -> BeamCheck {
    BeamCheck { considered: considered as u32, agreeing: agreeing as u32, through_walls: 0, short: 0 }
}

fn fix(pose: Pose2, agreeing: usize) -> GlobalFix {
    let refined = IcpResult { pose, rms_m: 0.01, inlier_ratio: 0.95, iterations: 5, converged: true, degenerate: false, accepted: true, inliers: 500, information: nalgebra::Matrix3::identity(), information_length_m: 1.0 };
    GlobalFix {
        pose,
        search: Match { pose, score: 0.9 },
        sub_cell: SubCell { pose, rms_m: 0.01, inliers: 500, eigen_ratio: 0.5 },
        beams: beams(600, agreeing),
        refined,
        outcome: crate::localize::MatchOutcome { pose, rejection: None, icp: refined, eigen_ratio: 0.5, sd_m: 0.001, sd_rad: 0.001, cost: 1e-4, guess_cost: 1e-4 },
        candidates: 3,
    }
}

fn answer(at_ms: u64, result: Result<GlobalFix, NotLocalized>, tracked: Option<(Pose2, BeamCheck)>) -> Answer {
    Answer { scan_stamp: stamp(at_ms), result: Ok(result), tracked, sigmas: 3.0, elapsed_ms: 1.0 }
}

#[test]
fn never_localised_searches_and_resets_then_confirms() {
    let mut r = Recovery::new(RecoveryParams::default());
    assert!(matches!(r.mode(), Mode::Searching { lost: false, .. }));
    assert_eq!(r.flags(), 0, "not lost: never localised");
    assert_eq!(r.wants_search(None), Some(None));
    let pose = Pose2::new(1.0, 2.0, 0.5);
    assert_eq!(r.answer(&answer(100, Ok(fix(pose, 590)), None)), Decision::Reset { fix: pose, scan_stamp: stamp(100) });
    assert!(matches!(r.mode(), Mode::Confirming { .. }));
    assert_eq!(r.wants_search(None), None, "no search while confirming");
    assert_eq!(r.tracked(Tracked::Fix, Some(0.9), stamp(200)), Decision::Keep);
    assert_eq!(r.mode(), Mode::Tracking);
    assert_eq!((r.relocalisations, r.lost_events), (1, 0));
}

#[test]
fn ambiguity_is_flagged_until_a_fix() {
    let mut r = Recovery::new(RecoveryParams::default());
    let best = crate::global::Candidate { search: Match { pose: Pose2::default(), score: 0.9 }, beams: beams(600, 590) };
    let ambiguous = NotLocalized::Ambiguous { best, alternative: best };
    assert_eq!(r.answer(&answer(100, Err(ambiguous), None)), Decision::Keep);
    assert_eq!(r.flags(), flags::AMBIGUOUS);
    r.answer(&answer(200, Ok(fix(Pose2::default(), 590)), None));
    assert_eq!(r.flags(), 0);
}

#[test]
fn misses_in_a_row_make_it_lost_and_a_fix_clears_it_after_confirmation() {
    let mut r = Recovery::new(RecoveryParams::default());
    r.operator_pose();
    assert_eq!(r.tracked(Tracked::Contradicts, Some(0.9), stamp(100)), Decision::Keep);
    assert_eq!(r.tracked(Tracked::Fix, Some(0.9), stamp(200)), Decision::Keep, "a good scan resets the count");
    assert_eq!(r.tracked(Tracked::Contradicts, Some(0.9), stamp(300)), Decision::Keep);
    assert_eq!(r.tracked(Tracked::Contradicts, Some(0.9), stamp(400)), Decision::Keep);
    assert!(matches!(r.tracked(Tracked::Contradicts, Some(0.9), stamp(500)), Decision::Lost(_)));
    assert_eq!(r.flags(), flags::LOST);
    assert_eq!(r.lost_events, 1);
    // An answer for a scan from before the loss is not trusted.
    assert_eq!(r.answer(&answer(450, Ok(fix(Pose2::default(), 590)), None)), Decision::Keep);
    assert!(matches!(r.answer(&answer(600, Ok(fix(Pose2::default(), 590)), None)), Decision::Reset { .. }));
    assert_eq!(r.flags(), flags::LOST, "LOST holds until the next scan confirms the fix");
    // The fix does not hold: searching again, still lost.
    r.tracked(Tracked::Contradicts, Some(0.9), stamp(700));
    assert!(matches!(r.mode(), Mode::Searching { lost: true, .. }));
    r.answer(&answer(800, Ok(fix(Pose2::default(), 590)), None));
    r.tracked(Tracked::Fix, Some(0.9), stamp(900));
    assert_eq!((r.mode(), r.flags()), (Mode::Tracking, 0));
}

#[test]
fn a_much_better_fit_elsewhere_is_lost_a_near_or_weak_one_is_not() {
    let params = RecoveryParams::default();
    let mut r = Recovery::new(params);
    r.operator_pose();
    for k in 0..params.check_every {
        r.tracked(Tracked::Fix, Some(0.9), stamp(u64::from(k)));
    }
    assert_eq!(r.wants_search(None), Some(None), "a periodic check");
    let tracked = Pose2::new(1.0, 1.0, 0.0);
    // The search agrees with the tracker (same place): nothing.
    assert_eq!(r.answer(&answer(10, Ok(fix(Pose2::new(1.02, 1.0, 0.0), 590)), Some((tracked, beams(600, 585))))), Decision::Keep);
    // Elsewhere, but the tracked pose explains the scan about as well: not lost.
    assert_eq!(r.answer(&answer(11, Ok(fix(Pose2::new(3.0, 1.0, 0.0), 590)), Some((tracked, beams(600, 586))))), Decision::Keep);
    // Elsewhere and far better: lost.
    assert!(matches!(r.answer(&answer(12, Ok(fix(Pose2::new(3.0, 1.0, 0.0), 590)), Some((tracked, beams(600, 300))))), Decision::Lost(_)));
    assert_eq!(r.flags(), flags::LOST);
}

#[test]
fn an_operator_hint_alternates_with_the_whole_map() {
    let mut r = Recovery::new(RecoveryParams::default());
    r.operator_pose();
    r.hint_failed(stamp(100));
    let hint = Pose2::new(1.0, 1.0, 0.0);
    let first = r.wants_search(Some(hint)).flatten();
    assert_eq!(first.map(|w| w.centre), Some(hint));
    assert_eq!(r.wants_search(Some(hint)), Some(None), "then the whole map");
    assert!(r.wants_search(Some(hint)).flatten().is_some());
}

#[test]
fn a_terrible_fit_right_after_a_good_track_is_lost_at_once_a_weak_one_is_not() {
    let p = RecoveryParams::default();
    let mut r = Recovery::new(p);
    r.operator_pose();
    // Not yet trusted: a terrible first scan is one miss, not a loss.
    assert_eq!(r.tracked(Tracked::Contradicts, Some(0.1), stamp(100)), Decision::Keep);
    for k in 0..p.well_tracked {
        assert_eq!(r.tracked(Tracked::Fix, Some(0.95), stamp(200 + 100 * u64::from(k))), Decision::Keep);
    }
    // A miss that still fits half the points (a passer-by, a weak geometry): one miss, and the
    // scan goes to the whole-map search at once.
    assert_eq!(r.tracked(Tracked::Contradicts, Some(0.5), stamp(1000)), Decision::Keep);
    assert_eq!(r.wants_search(None), Some(None), "a miss is checked by the search at once");
    for k in 0..p.well_tracked {
        r.tracked(Tracked::Fix, Some(0.95), stamp(1100 + 100 * u64::from(k)));
    }
    let Decision::Lost(why) = r.tracked(Tracked::Contradicts, Some(0.2), stamp(2000)) else { panic!("a terrible fit after a good track is not lost") };
    assert!(why.contains("20 %"), "{why}");
    assert_eq!((r.flags(), r.lost_events), (flags::LOST, 1));
}

#[test]
fn doubtful_misses_never_make_it_lost_but_go_to_the_search() {
    // Issue 18: open floor beyond the laser's range leaves a few points on one wall; those scans
    // miss the gate for lack of evidence, and rt-loop's bounded dead reckoning carries the robot.
    let mut r = Recovery::new(RecoveryParams::default());
    r.operator_pose();
    assert_eq!(r.tracked(Tracked::Doubtful, Some(0.9), stamp(0)), Decision::Keep);
    assert_eq!(r.wants_search(None), Some(None), "the first doubtful scan is checked by the search");
    assert_eq!(r.wants_search(None), None, "the next ones only every check_every-th");
    for k in 1..50 {
        assert_eq!(r.tracked(Tracked::Doubtful, Some(0.9), stamp(100 * k)), Decision::Keep);
    }
    assert_eq!((r.mode(), r.flags(), r.lost_events), (Mode::Tracking, 0, 0));
    assert_eq!(r.wants_search(None), Some(None), "a long doubtful stretch is still checked");
    // Contradictions count across the doubtful scans between them; only a fix resets them.
    assert_eq!(r.tracked(Tracked::Contradicts, Some(0.9), stamp(6000)), Decision::Keep);
    assert_eq!(r.tracked(Tracked::Doubtful, Some(0.9), stamp(6100)), Decision::Keep);
    assert_eq!(r.tracked(Tracked::Contradicts, Some(0.9), stamp(6200)), Decision::Keep);
    assert_eq!(r.tracked(Tracked::Doubtful, Some(0.9), stamp(6300)), Decision::Keep);
    assert!(matches!(r.tracked(Tracked::Contradicts, Some(0.9), stamp(6400)), Decision::Lost(_)));
}

#[test]
fn a_miss_is_doubtful_only_for_lack_of_evidence() {
    use crate::localize::{Miss, Rejection};
    assert_eq!(Tracked::of(true, None), Tracked::Fix);
    assert_eq!(Tracked::of(false, None), Tracked::Contradicts, "no reason given: the safe side");
    let doubtful = [Miss::NoPoints, Miss::Rejected(Rejection::TooFewPoints { inliers: 12 }), Miss::Rejected(Rejection::Degenerate { eigen_ratio: 1e-4 }), Miss::Rejected(Rejection::Ambiguous { other: Pose2::default() }), Miss::Weak { rejection: Rejection::Residuals { rms_m: 0.02 }, inliers: 47 }];
    for m in doubtful {
        assert_eq!(Tracked::of(false, Some(&m)), Tracked::Doubtful, "{m}");
    }
    let contradicting = [Miss::Rejected(Rejection::Residuals { rms_m: 0.03 }), Miss::Rejected(Rejection::FewInliers { ratio: 0.3 }), Miss::Unexplained(0.4)];
    for m in contradicting {
        assert_eq!(Tracked::of(false, Some(&m)), Tracked::Contradicts, "{m}");
    }
}
