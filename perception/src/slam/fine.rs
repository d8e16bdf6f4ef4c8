//! The builder's last stage: millimetre refinement of the pose graph (issue 12). The front end
//! and the loop closures match on submap likelihood fields of 2.5–5 cm cells, which leaves the
//! graph consistent to a few millimetres per match, but those errors are correlated along a pass:
//! on simulated lab drives a whole return pass sat 8–10 mm off the first one, which drew its walls
//! a 2 cm cell into free space (per-scan noise of the same size does not: the counting grid
//! averages it out, example `slam_vs_truth`, `NOISE_SWEEP`).
//!
//! So, after the pose graph, every node's scan is matched with the localiser's refinement and
//! quality gate (issue 18: point-to-line ICP, [`crate::localize::refine`]) against the points of
//! a few scans of an EARLIER OR LATER PASS near it (other nodes more than `gap` scans away, each
//! with its neighbours in time, in that node's frame), and every gated match becomes a stiff
//! relative edge between the two nodes — the multi-view registration of Lu and Milios ("Globally
//! consistent range scan alignment", Autonomous Robots 1997) on top of Cartographer's graph. The
//! graph keeps all its sequential and loop-closure edges; node 0 stays fixed (the map frame).
//! Matches the gate refuses add nothing and are counted by reason. Rounds repeat with the
//! refined poses (new targets, new matches) while they still move the nodes.

use std::collections::{BTreeMap, HashMap};

use shared_types::config::perception::Icp;
use shared_types::Pose2;

use super::graph::{self, Edge};
use super::ScanInput;
use crate::localize::{refine, Cloud, Gate, Metric, Rejection};

/// Settings of the refinement stage (part of [`super::SlamConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FineConfig {
    /// Rounds of match + optimise (0: the stage is off).
    pub rounds: usize,
    /// Other-pass nodes matched per node, nearest first, at most one per pass.
    pub candidates: usize,
    /// Only nodes closer than this are matched (m).
    pub radius: f64,
    /// A target node's scans: itself and this many before and after it.
    pub target_half_width: usize,
    /// A matched node's scans: itself and this many before and after it.
    pub source_half_width: usize,
    /// Voxel of the target and source points (m): the mean of the points in each.
    pub voxel: f64,
    /// Floor of an edge's σ: translation (m), rotation (rad).
    pub min_sigma: (f64, f64),
    /// A round that moves no node more than this (m) is the last.
    pub converged_m: f64,
    /// How the finished map is re-anchored on the first scan's gated fit (see [`Anchor`]).
    pub anchor: Anchor,
}

/// What of the first scan's fit in the finished map is used to move the map. The default is the
/// translation: on four simulated lab drives (session 10, `examples/map_error_walls.rs`) the fit's
/// turn was 0.03–0.15° even from the simulator's true poses, a single view's error that, applied
/// to the whole map about its first scan, moved walls 3–4 m away by up to 10 mm, a 2 cm cell into
/// free space (occupied in true free 2.8 / 7.1 / 6.7 / 10.8 % with the turn, 1.3 / 1.6 / 1.3 / 3.2 %
/// with the translation alone, 1.2 / 1.7 / 1.2 / 3.5 % from the true poses; no re-anchoring at all:
/// 1.3 / 3.7 / 1.2 / 4.0 %). The graph's rotation about node 0 is pinned by the whole drive's
/// matches instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Anchor {
    /// The map stays where the graph put it (node 0 fixed).
    Off,
    /// The map is shifted by the fit's translation only.
    Translation,
    /// The map is moved by the whole fit (translation and rotation about the first scan).
    Full,
}

impl Default for FineConfig {
    fn default() -> FineConfig {
        FineConfig { rounds: 2, candidates: 6, radius: 5.0, target_half_width: 10, source_half_width: 0, voxel: 0.01, min_sigma: (0.002, 0.002), converged_m: 0.0005, anchor: Anchor::Translation }
    }
}

/// What the stage did.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct FineStats {
    /// Rounds whose poses were kept (see [`FineStats::undone`]).
    pub rounds: usize,
    /// Matches tried (all rounds).
    pub tried: usize,
    /// Matches the gate accepted and the graph used.
    pub accepted: usize,
    /// Matches the gate refused, by reason (all rounds).
    pub rejected: BTreeMap<String, usize>,
    /// Nodes of the last round with no accepted match (left to the rest of the graph).
    pub nodes_unmatched: usize,
    /// Largest node move per round (m).
    pub max_move_m: Vec<f64>,
    /// Per round, the mean distance between the poses the round started from and its accepted
    /// matches (m): how far the poses disagree with the other passes' views.
    pub mean_disagreement_m: Vec<f64>,
    /// The last round was undone: its poses disagreed with the other passes no less than the
    /// ones before it ([`run`]), which were kept.
    pub undone: bool,
    /// How far the first scan's fit in the finished map lay from its pose (m, rad): the map was
    /// moved by that much to put it back.
    pub anchor_shift_m: Option<f64>,
    /// … the heading part (rad); the map is turned by it only with [`Anchor::Full`].
    pub anchor_shift_rad: Option<f64>,
    /// Why the first scan's fit was refused (the map was then left where the graph put it).
    pub anchor_rejected: Option<String>,
}

/// Target clouds kept at once (about 2,000 points each).
const MAX_CACHED_TARGETS: usize = 256;

/// ICP for mm refinement from a guess already within a few centimetres.
fn icp_params() -> Icp {
    Icp {
        max_iterations: 30,
        reject_rms_m: 0.035,
        max_correspondence_start_m: 0.1,
        max_correspondence_end_m: 0.03,
        converge_translation_m: 0.0001,
        converge_rotation_rad: 0.0001,
        min_inlier_ratio: 0.6,
    }
}

fn reason(r: &Rejection) -> &'static str {
    match r {
        Rejection::NotConverged => "not_converged",
        Rejection::Residuals { .. } => "residuals",
        Rejection::FewInliers { .. } => "few_inliers",
        Rejection::TooFewPoints { .. } => "too_few_points",
        Rejection::Degenerate { .. } => "degenerate",
        Rejection::Uncertain { .. } => "uncertain",
        Rejection::WorseThanGuess { .. } => "worse_than_guess",
        Rejection::Ambiguous { .. } => "ambiguous",
    }
}

/// The mean of the points in each `voxel` cell, in cell order (deterministic).
pub fn voxel_means(points: impl Iterator<Item = [f64; 2]>, voxel: f64) -> Vec<[f64; 2]> {
    let mut cells: BTreeMap<(i64, i64), (f64, f64, f64)> = BTreeMap::new();
    for p in points {
        let c = cells.entry(((p[0] / voxel).floor() as i64, (p[1] / voxel).floor() as i64)).or_insert((0.0, 0.0, 0.0));
        *c = (c.0 + p[0], c.1 + p[1], c.2 + 1.0);
    }
    cells.values().map(|&(x, y, n)| [x / n, y / n]).collect()
}

/// The input of the stage: de-skewed scans (points in `base`), every scan's pose, which scan
/// each graph node is.
pub struct Input<'a> {
    /// Scans, de-skewed by the poses (see [`super::deskew::with_poses`]).
    pub scans: &'a [ScanInput],
    /// Scan index of each node.
    pub node_scans: &'a [usize],
    /// Points farther than this from the laser are not used (m).
    pub range: f64,
    /// Other-pass nodes are more than this many scans away.
    pub gap: usize,
    /// Huber threshold of the new edges.
    pub huber: f64,
}

/// One round's matches: an edge per gated match of node `to` against other-pass node `from`.
/// `poses`: every scan's pose; `nodes`: the graph's node poses.
pub fn matches(input: &Input<'_>, poses: &[Pose2], nodes: &[Pose2], config: &FineConfig, stats: &mut FineStats) -> Vec<Edge> {
    let (params, gate) = (icp_params(), Gate::default());
    let in_range = |p: &&[f64; 2]| p[0].hypot(p[1]) <= input.range;
    // The points of scans s − half … s + half in scan s's frame, one mean per voxel.
    let window = |s: usize, half: usize| {
        let node_from_map = poses[s].inverse();
        let (a, b) = (s.saturating_sub(half), (s + half).min(input.scans.len() - 1));
        let points = (a..=b).flat_map(|j| {
            let rel = node_from_map.compose(&poses[j]);
            input.scans[j].points.iter().filter(in_range).map(move |p| {
                let (x, y) = rel.transform_point(p[0], p[1]);
                [x, y]
            })
        });
        voxel_means(points, config.voxel)
    };
    let source = |k: usize| window(input.node_scans[k], config.source_half_width);
    // Target clouds by node, with the node k that last used each (for the eviction below).
    let mut targets: HashMap<usize, (Option<Cloud>, usize)> = HashMap::new();
    let target = |m: usize| Cloud::new(window(input.node_scans[m], config.target_half_width), "fine-refinement target").ok();
    let mut edges = Vec::new();
    let mut disagreement = 0.0;
    stats.nodes_unmatched = 0;
    for k in 0..nodes.len() {
        let sk = input.node_scans[k];
        let mut near: Vec<(f64, usize)> = (0..nodes.len())
            .filter(|&m| input.node_scans[m].abs_diff(sk) > input.gap)
            .map(|m| (nodes[m].distance_to(&nodes[k]), m))
            .filter(|(d, _)| *d <= config.radius)
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        // At most one node per pass: nodes within `gap` scans of a chosen one are the same pass.
        let mut chosen: Vec<usize> = Vec::new();
        for (_, m) in near {
            if chosen.len() >= config.candidates {
                break;
            }
            if chosen.iter().all(|&c| input.node_scans[c].abs_diff(input.node_scans[m]) > input.gap) {
                chosen.push(m);
            }
        }
        let points = source(k);
        let mut matched = false;
        for m in chosen {
            let entry = targets.entry(m).or_insert_with(|| (target(m), k));
            entry.1 = k;
            let Some(cloud) = entry.0.as_ref() else { continue };
            // Node poses are the graph's; the target is in scan m's frame, which is node m's.
            let guess = poses[input.node_scans[m]].inverse().compose(&poses[sk]);
            stats.tried += 1;
            let outcome = refine(cloud, &points, guess, &params, Metric::PointToLine, &gate);
            if let Some(r) = &outcome.rejection {
                *stats.rejected.entry(reason(r).to_string()).or_default() += 1;
                continue;
            }
            stats.accepted += 1;
            disagreement += outcome.pose.distance_to(&guess);
            matched = true;
            // An edge to node m alone, not shared out over the nodes of its window: on the lab
            // drives sharing gave 2.2–2.6 % occupied cells in free space, m alone 1.3 %.
            let st = outcome.sd_m.max(config.min_sigma.0);
            let sr = outcome.sd_rad.max(config.min_sigma.1);
            edges.push(Edge { from: m, to: k, measurement: outcome.pose, information: [1.0 / (st * st), 1.0 / (st * st), 1.0 / (sr * sr)], huber: Some(input.huber) });
        }
        if !matched {
            stats.nodes_unmatched += 1;
        }
        // A bounded cache: a long log's thousands of target clouds would not fit in memory
        // (fr079: ~1,000 nodes, ~2,000 points each); a node is a target of its few nearest other-pass nodes.
        // Evicted least recently used first: consecutive nodes share most of their targets
        // (clearing the whole cache instead rebuilt 1424 targets for fr079's 988 nodes per round).
        while targets.len() > MAX_CACHED_TARGETS {
            let Some(oldest) = targets.iter().min_by_key(|(m, (_, used))| (*used, **m)).map(|(m, _)| *m) else { break };
            targets.remove(&oldest);
        }
    }
    stats.mean_disagreement_m.push(if edges.is_empty() { 0.0 } else { disagreement / edges.len() as f64 });
    edges
}

/// Runs the rounds: matches from the current poses, then the graph with the old edges and the
/// new ones; `poses_of(nodes)` gives every scan's pose from the node poses (the builder's
/// interpolation), `deskew(poses)` the scans de-skewed by them.
pub fn run(
    input_base: &Input<'_>,
    nodes: &mut [Pose2],
    edges: &[Edge],
    config: &FineConfig,
    poses_of: &dyn Fn(&[Pose2]) -> Vec<Pose2>,
    deskew: &dyn Fn(&[Pose2]) -> Vec<ScanInput>,
) -> FineStats {
    let mut stats = FineStats::default();
    // The poses that agreed best with the other passes so far, with that mean disagreement.
    let mut best: Option<(f64, Vec<Pose2>)> = None;
    for _ in 0..config.rounds {
        let poses = poses_of(nodes);
        let scans = deskew(&poses);
        let input = Input { scans: &scans, ..*input_base };
        let fine = matches(&input, &poses, nodes, config, &mut stats);
        let disagreement = stats.mean_disagreement_m.last().copied().unwrap_or(0.0);
        // The rounds are a fixed-point iteration that need not converge (new targets from the
        // moved poses, new matches): on four simulated 2 cm lab drives (session 13) the nodes
        // still moved 4–10 mm in the 4th and 6th round, and one drive walked off, the mean pose
        // error 2.4 → 3.0 → 6.8 → 12.1 mm after 1, 2, 4, 8 rounds (occupied in true free
        // 0.4 → 0.4 → 6.1 → 12 %). The mean disagreement of the poses with the matches tracked
        // it: 2.96, 1.94, 1.74, then 2.00 mm. So a round whose poses disagree no less than the
        // best poses before it is undone and the stage ends there.
        if let Some((lowest, kept)) = &best {
            if !fine.is_empty() && disagreement >= *lowest {
                nodes.copy_from_slice(kept);
                stats.rounds -= 1;
                stats.undone = true;
                break;
            }
        }
        stats.rounds += 1;
        if fine.is_empty() {
            stats.max_move_m.push(0.0);
            break;
        }
        let before = nodes.to_vec();
        let all: Vec<Edge> = edges.iter().copied().chain(fine).collect();
        graph::optimise(nodes, &all, 20);
        let moved = before.iter().zip(nodes.iter()).map(|(a, b)| a.distance_to(b)).fold(0.0, f64::max);
        best = Some((disagreement, before));
        stats.max_move_m.push(moved);
        if moved < config.converged_m {
            break;
        }
    }
    if config.rounds > 0 && nodes.len() > 1 && config.anchor != Anchor::Off {
        let poses = poses_of(nodes);
        let scans = deskew(&poses);
        let input = Input { scans: &scans, ..*input_base };
        match anchor(&input, &poses, config) {
            Ok(fit) => {
                let first = if config.anchor == Anchor::Translation { Pose2::new(fit.x, fit.y, nodes[0].theta) } else { fit };
                // Move the map so that the first scan fits it at its own (odometry) pose.
                let correction = nodes[0].compose(&first.inverse());
                for node in nodes.iter_mut().skip(1) {
                    *node = correction.compose(node);
                }
                stats.anchor_shift_m = Some(first.distance_to(&nodes[0]));
                stats.anchor_shift_rad = Some(shared_types::geometry::wrap_angle(fit.theta - nodes[0].theta));
            }
            Err(why) => stats.anchor_rejected = Some(why),
        }
    }
    stats
}

/// Where the first scan fits the finished map: the first scans while the odometry stands still
/// at the start (all at the first scan's pose), matched with the gate against the points of every
/// scan more than `gap` scans later within `radius` of the start. The map frame is the first
/// scan's pose; the graph holds that pose fixed and places the rest by a chain of early
/// front-end matches, whose few millimetres then offset the whole map from it (lab drives: the
/// refined poses sat (+3.5, −1.5) mm off the truth nearly everywhere, example `slam_vs_truth`).
pub fn anchor(input: &Input<'_>, poses: &[Pose2], config: &FineConfig) -> Result<Pose2, String> {
    let odom0 = input.scans[0].odom;
    let still = input.scans.iter().take(input.gap).take_while(|s| s.odom.distance_to(&odom0) < 1e-3 && shared_types::geometry::wrap_angle(s.odom.theta - odom0.theta).abs() < 1e-3).count();
    let in_range = |p: &&[f64; 2]| p[0].hypot(p[1]) <= input.range;
    let first_from_map = poses[0].inverse();
    let source = voxel_means(
        (0..still.max(1)).flat_map(|j| {
            let rel = first_from_map.compose(&poses[j]);
            input.scans[j].points.iter().filter(in_range).map(move |p| {
                let (x, y) = rel.transform_point(p[0], p[1]);
                [x, y]
            })
        }),
        config.voxel,
    );
    let target = voxel_means(
        (input.gap + 1..input.scans.len()).filter(|&j| poses[j].distance_to(&poses[0]) <= config.radius).flat_map(|j| {
            let pose = poses[j];
            input.scans[j].points.iter().filter(in_range).map(move |p| {
                let (x, y) = pose.transform_point(p[0], p[1]);
                [x, y]
            })
        }),
        config.voxel,
    );
    if target.is_empty() {
        return Err("no later scans near the start".into());
    }
    let cloud = Cloud::new(target, "fine-refinement map").map_err(|e| e.to_string())?;
    let outcome = refine(&cloud, &source, poses[0], &icp_params(), Metric::PointToLine, &Gate::default());
    match outcome.rejection {
        None => Ok(outcome.pose),
        Some(r) => Err(r.to_string()),
    }
}

#[cfg(test)]
#[path = "fine_tests.rs"]
mod tests;
