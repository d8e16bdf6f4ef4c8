//! Tests of the refinement stage on synthetic rooms (ray-cast scans, exact poses).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use shared_types::Pose2;

use super::*;

/// A wall from `a` to `b`.
type Segment = ([f64; 2], [f64; 2]);

fn rectangle(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<Segment> {
    vec![([x0, y0], [x1, y0]), ([x1, y0], [x1, y1]), ([x1, y1], [x0, y1]), ([x0, y1], [x0, y0])]
}

/// A 360° scan (0.5° steps) of `walls` from `pose`, points in `base`, ranges ≤ 8 m.
fn scan(walls: &[Segment], pose: Pose2, stamp: f64) -> ScanInput {
    let mut points = Vec::new();
    for k in 0..720 {
        let a = pose.theta + (k as f64 * 0.5).to_radians();
        let (dx, dy) = (a.cos(), a.sin());
        let mut best = 8.0f64;
        for (p, q) in walls {
            // Ray (pose + t·d) against segment p + u·(q − p).
            let (ex, ey) = (q[0] - p[0], q[1] - p[1]);
            let den = dx * ey - dy * ex;
            if den.abs() < 1e-12 {
                continue;
            }
            let (wx, wy) = (p[0] - pose.x, p[1] - pose.y);
            let t = (wx * ey - wy * ex) / den;
            let u = (wx * dy - wy * dx) / den;
            if t > 0.05 && (0.0..=1.0).contains(&u) {
                best = best.min(t);
            }
        }
        if best < 8.0 {
            let (x, y) = pose.inverse().transform_point(pose.x + best * dx, pose.y + best * dy);
            points.push([x, y]);
        }
    }
    ScanInput { stamp, odom: pose, points, beam_times: Vec::new(), base_from_laser: Pose2::default() }
}

/// Out along y = 1 and back along y = 2.5: two passes through the same room.
fn two_passes() -> Vec<Pose2> {
    let out = (0..30).map(|i| Pose2::new(1.0 + 0.12 * i as f64, 1.0, 0.0));
    let back = (0..30).map(|i| Pose2::new(4.5 - 0.12 * i as f64, 2.5, std::f64::consts::PI));
    out.chain(back).collect()
}

/// A room with a box in it (every direction of SE(2) pinned).
fn room() -> Vec<Segment> {
    let mut walls = rectangle(0.0, 0.0, 6.0, 4.0);
    walls.extend(rectangle(2.5, 1.6, 3.3, 2.0));
    walls
}

fn run_on(walls: &[Segment], truth: &[Pose2], nodes: &mut [Pose2], edges: &[Edge]) -> FineStats {
    let scans: Vec<ScanInput> = truth.iter().enumerate().map(|(i, p)| scan(walls, *p, 0.1 * i as f64)).collect();
    let node_scans: Vec<usize> = (0..truth.len()).collect();
    let input = Input { scans: &scans, node_scans: &node_scans, range: 8.0, gap: 10, huber: 2.0 };
    let scans_again = scans.clone();
    run(&input, nodes, edges, &FineConfig::default(), &|n| n.to_vec(), &|_| scans_again.clone())
}

#[test]
fn a_drifted_pass_is_pulled_back_onto_the_first() {
    // The failure seen on simulated lab drives: the whole return pass 8–10 mm off the first one,
    // and the graph's own chain agreeing with the drift (its edges measured from the drifted
    // poses, loosely: 5 cm).
    let walls = room();
    let truth = two_passes();
    let drift = Pose2::new(0.008, -0.006, 0.004);
    let mut nodes: Vec<Pose2> = truth.iter().enumerate().map(|(i, p)| if i >= 30 { drift.compose(p) } else { *p }).collect();
    let edges: Vec<Edge> = (1..nodes.len())
        .map(|i| Edge { from: i - 1, to: i, measurement: nodes[i - 1].inverse().compose(&nodes[i]), information: [400.0, 400.0, 400.0], huber: None })
        .collect();
    let off = |nodes: &[Pose2]| nodes.iter().zip(&truth).map(|(n, t)| n.distance_to(t)).fold(0.0, f64::max);
    assert!(off(&nodes) > 0.009);
    let stats = run_on(&walls, &truth, &mut nodes, &edges);
    assert!(stats.accepted > 0, "{stats:?}");
    for (i, (n, t)) in nodes.iter().zip(&truth).enumerate() {
        assert!(n.distance_to(t) < 0.002, "node {i} still {:.1} mm off the truth: {stats:?}", n.distance_to(t) * 1e3);
        assert!(shared_types::geometry::wrap_angle(n.theta - t.theta).abs() < 0.001, "node {i} heading {:.4} vs {:.4}", n.theta, t.theta);
    }
    assert!(stats.anchor_shift_m.is_some_and(|d| d < 0.002), "{stats:?}");
}

#[test]
fn a_match_the_gate_refuses_leaves_the_pose_alone_and_is_counted() {
    // A long corridor seen 8 m either way: nothing pins the position along it, so the gate
    // refuses every match (degenerate or uncertain) and no node may move.
    let walls = vec![([-100.0, 0.0], [100.0, 0.0]), ([-100.0, 2.0], [100.0, 2.0])];
    let truth = two_passes().iter().map(|p| Pose2::new(p.x, if p.y < 2.0 { 0.7 } else { 1.3 }, p.theta)).collect::<Vec<_>>();
    let mut nodes = truth.clone();
    nodes[45].x += 0.01;
    let before = nodes.clone();
    let stats = run_on(&walls, &truth, &mut nodes, &[]);
    assert!(stats.tried > 0, "{stats:?}");
    assert_eq!(stats.accepted, 0, "{stats:?}");
    assert_eq!(stats.rejected.values().sum::<usize>(), stats.tried, "{stats:?}");
    assert_eq!(stats.nodes_unmatched, truth.len(), "{stats:?}");
    assert_eq!(nodes, before, "a refused match moved a node");
    assert!(stats.anchor_rejected.is_some(), "the first scan's fit along a corridor must be refused: {stats:?}");
}

#[test]
fn voxel_means_average_each_cell() {
    let means = voxel_means([[0.001, 0.002], [0.003, 0.004], [0.015, 0.0]].into_iter(), 0.01);
    assert_eq!(means.len(), 2);
    assert!((means[0][0] - 0.002).abs() < 1e-12 && (means[0][1] - 0.003).abs() < 1e-12, "{means:?}");
    assert_eq!(means[1], [0.015, 0.0]);
}

#[test]
fn a_biased_first_scan_shifts_the_map_but_does_not_turn_it() {
    // The first scan alone, seen a little turned (0.2°: on the session-10 lab drives its fit
    // against the finished map turned 0.03–0.15° even when every pose was the simulator's
    // true one): turning the whole map about it by that much moved the far walls up to 15 mm
    // at 4.5 m, a 2 cm cell into free space; its translation is kept.
    let walls = room();
    let truth = two_passes();
    let mut scans: Vec<ScanInput> = truth.iter().enumerate().map(|(i, p)| scan(&walls, *p, 0.1 * i as f64)).collect();
    let turn = Pose2::new(0.0, 0.0, 0.2f64.to_radians());
    scans[0].points = scans[0].points.iter().map(|p| { let (x, y) = turn.transform_point(p[0], p[1]); [x, y] }).collect();
    let node_scans: Vec<usize> = (0..truth.len()).collect();
    let input = Input { scans: &scans, node_scans: &node_scans, range: 8.0, gap: 10, huber: 2.0 };
    let edges: Vec<Edge> = (1..truth.len())
        .map(|i| Edge { from: i - 1, to: i, measurement: truth[i - 1].inverse().compose(&truth[i]), information: [1e4, 1e4, 1e4], huber: None })
        .collect();
    let worst = |config: &FineConfig| {
        let mut nodes = truth.clone();
        let stats = run(&input, &mut nodes, &edges, config, &|n| n.to_vec(), &|_| scans.clone());
        assert!(stats.anchor_shift_rad.is_some_and(|r| r.abs() > 0.001), "the fit must see the turned first scan: {stats:?}");
        nodes.iter().zip(&truth).map(|(n, t)| n.distance_to(t)).fold(0.0, f64::max)
    };
    let full = worst(&FineConfig { anchor: Anchor::Full, ..FineConfig::default() });
    assert!(full > 0.005, "turning the map by the first scan's fit moves the far nodes: {:.1} mm", 1e3 * full);
    // What is left is node 0's own turned matches against the other pass, which the graph
    // shares out (no re-anchoring: the same).
    let default = worst(&FineConfig::default());
    assert!(default < 0.5 * full && default < 0.005, "the default re-anchoring moved a node {:.1} mm off the truth (turned: {:.1} mm)", 1e3 * default, 1e3 * full);
}

#[test]
fn a_round_whose_poses_disagree_more_with_the_other_pass_is_undone() {
    // Round 1 sees the true scans and pulls the drifted return pass back; from round 2 on the
    // return pass's scans are seen 1° turned (a view that no pose explains as well): its matches
    // disagree with the poses more than round 1's did with the drifted ones, so the stage ends
    // and keeps the poses that agreed best. Anchor off: only the rounds move nodes.
    let walls = room();
    let truth = two_passes();
    let scans: Vec<ScanInput> = truth.iter().enumerate().map(|(i, p)| scan(&walls, *p, 0.1 * i as f64)).collect();
    let turn = Pose2::new(0.0, 0.0, 1f64.to_radians());
    let turned: Vec<ScanInput> = scans
        .iter()
        .enumerate()
        .map(|(i, s)| if i >= 30 { ScanInput { points: s.points.iter().map(|p| { let (x, y) = turn.transform_point(p[0], p[1]); [x, y] }).collect(), ..s.clone() } } else { s.clone() })
        .collect();
    let node_scans: Vec<usize> = (0..truth.len()).collect();
    let input = Input { scans: &scans, node_scans: &node_scans, range: 8.0, gap: 10, huber: 2.0 };
    let drift = Pose2::new(0.008, -0.006, 0.004);
    let drifted: Vec<Pose2> = truth.iter().enumerate().map(|(i, p)| if i >= 30 { drift.compose(p) } else { *p }).collect();
    let edges: Vec<Edge> = (1..drifted.len())
        .map(|i| Edge { from: i - 1, to: i, measurement: drifted[i - 1].inverse().compose(&drifted[i]), information: [400.0, 400.0, 400.0], huber: None })
        .collect();
    let config = FineConfig { anchor: Anchor::Off, rounds: 4, ..FineConfig::default() };
    let calls = std::cell::Cell::new(0);
    let view = |_: &[Pose2]| {
        calls.set(calls.get() + 1);
        if calls.get() == 1 { scans.clone() } else { turned.clone() }
    };
    let mut nodes = drifted.clone();
    let stats = run(&input, &mut nodes, &edges, &config, &|n| n.to_vec(), &view);
    assert!(stats.undone, "{stats:?}");
    assert_eq!(stats.rounds, 0, "{stats:?}");
    assert!(stats.mean_disagreement_m.len() == 2 && stats.mean_disagreement_m[1] >= stats.mean_disagreement_m[0], "{stats:?}");
    assert_eq!(nodes, drifted, "the poses that agreed best (before round 1) are kept");
    // With every round seeing the true scans the rounds keep what they gained.
    let mut nodes = drifted.clone();
    let stats = run(&input, &mut nodes, &edges, &config, &|n| n.to_vec(), &|_| scans.clone());
    assert!(stats.rounds >= 1, "{stats:?}");
    assert!(nodes.iter().zip(&truth).all(|(n, t)| n.distance_to(t) < 0.002), "{stats:?}");
}
