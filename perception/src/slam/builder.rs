//! The map builder's loop: front end per scan, loop search per node, optimisation as closures
//! arrive (see the module doc for the method and its source).

use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

use super::bnb::{self, Window};
use super::deskew;
use super::field::{Field, Pyramid};
use super::fine;
use super::graph::{self, Edge};
use super::scan_match;
use super::{LoopClosure, ScanInput, SlamConfig, SlamError, SlamResult, SlamStats};

/// Levels of each finished submap's max-pyramid (top blocks of 2⁵ cells = 1.6 m at 5 cm).
const PYRAMID_DEPTH: usize = 6;
/// Fewer matching points than this: the scan is not matched.
const MIN_POINTS: usize = 20;

/// Called after each scan with (scans done, scans total).
pub trait Progress {
    /// One more scan done.
    fn update(&mut self, done: usize, total: usize);
}

impl<F: FnMut(usize, usize)> Progress for F {
    fn update(&mut self, done: usize, total: usize) {
        self(done, total)
    }
}

struct Active {
    first_scan: usize,
    inserted: usize,
    field: Field,
}

struct Finished {
    first_scan: usize,
    /// Graph node the submap is rigidly attached to, and that node's front-end pose.
    anchor_node: usize,
    anchor_frontend: Pose2,
    /// The submap's middle scan relative to the anchor (where the robot was while mapping it).
    middle_in_anchor: Pose2,
    last_scan: usize,
    pyramid: Pyramid,
}

/// Voxel filter: one point (the first) per voxel of edge `voxel`, beyond-range points dropped.
fn filter(points: &[[f64; 2]], voxel: f64, range: f64) -> Vec<[f64; 2]> {
    let mut seen = std::collections::HashSet::with_capacity(points.len());
    points
        .iter()
        .filter(|p| p[0].hypot(p[1]) <= range)
        .filter(|p| seen.insert(((p[0] / voxel).floor() as i64, (p[1] / voxel).floor() as i64)))
        .copied()
        .collect()
}

fn transform(pose: &Pose2, points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    points.iter().map(|p| { let (x, y) = pose.transform_point(p[0], p[1]); [x, y] }).collect()
}

fn check(config: &SlamConfig) -> Result<(), SlamError> {
    let positive = [
        ("submap_resolution", config.submap_resolution),
        ("hit_sigma", config.hit_sigma),
        ("match_range", config.match_range),
        ("voxel", config.voxel),
        ("resolution", config.resolution),
    ];
    for (name, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(SlamError::BadConfig { name, reason: format!("{v} is not a positive number") });
        }
    }
    if config.submap_scans == 0 || config.node_every == 0 {
        return Err(SlamError::BadConfig { name: "submap_scans/node_every", reason: "must be at least 1".into() });
    }
    Ok(())
}

/// Builds the trajectory. `source` names the input in errors.
pub fn build(scans: &[ScanInput], config: &SlamConfig, source: &str, progress: &mut dyn Progress) -> Result<SlamResult, SlamError> {
    check(config)?;
    if scans.is_empty() {
        return Err(SlamError::NoScans(source.to_string()));
    }
    let mut stats = SlamStats { scans: scans.len(), ..SlamStats::default() };
    let mut frontend: Vec<Pose2> = Vec::with_capacity(scans.len());
    let mut active: Vec<Active> = Vec::new();
    let mut finished: Vec<Finished> = Vec::new();
    let mut node_scans: Vec<usize> = Vec::new();
    let mut nodes: Vec<Pose2> = Vec::new();
    let mut edges: Vec<Edge> = Vec::new();
    let mut closures: Vec<LoopClosure> = Vec::new();
    let mut driven_since_closure = 0.0f64;
    let mut new_closures = 0usize;
    let mut last_optimised_node = 0usize;

    let mut deskewed: Vec<[f64; 2]> = Vec::new();
    for (i, scan) in scans.iter().enumerate() {
        // The sweep de-skewed by the front end's previous motion (constant velocity).
        let mut velocity = match i {
            0 | 1 => Pose2::default(),
            _ => deskew::twist(&frontend[i - 2], scans[i - 2].stamp, &frontend[i - 1], scans[i - 1].stamp),
        };
        deskew::deskew(scan, &velocity, &mut deskewed);
        let mut points = filter(&deskewed, config.voxel, config.match_range);
        // Front end: predict by odometry, refine against the older active submap.
        let pose = match frontend.last() {
            None => scan.odom,
            Some(prev) => {
                let prediction = prev.compose(&scans[i - 1].odom.inverse().compose(&scan.odom));
                let target = active.first().filter(|a| a.inserted > 0);
                match target {
                    Some(sub) if points.len() >= MIN_POINTS => {
                        let mut refined = scan_match::refine(&sub.field, &points, prediction, config.prior_weights, 20);
                        if !scan.beam_times.is_empty() && refined.score >= config.min_frontend_score {
                            // Once more with the sweep de-skewed by the motion just measured
                            // (previous pose → this refined one).
                            velocity = deskew::twist(prev, scans[i - 1].stamp, &refined.pose, scan.stamp);
                            deskew::deskew(scan, &velocity, &mut deskewed);
                            points = filter(&deskewed, config.voxel, config.match_range);
                            refined = scan_match::refine(&sub.field, &points, prediction, config.prior_weights, 20);
                        }
                        if refined.score >= config.min_frontend_score {
                            refined.pose
                        } else {
                            stats.doubtful_scans += 1;
                            prediction
                        }
                    }
                    _ => {
                        stats.empty_scans += 1;
                        prediction
                    }
                }
            }
        };
        if let Some(prev) = frontend.last() {
            driven_since_closure += prev.distance_to(&pose) + 0.2 * wrap_angle(pose.theta - prev.theta).abs();
        }
        frontend.push(pose);
        // Insert into the active submaps; start and finish submaps.
        if active.last().is_none_or(|a| a.inserted >= config.submap_scans) {
            active.push(Active { first_scan: i, inserted: 0, field: Field::new(config.submap_resolution, config.hit_sigma) });
        }
        let hits = transform(&pose, &filter(&deskewed, config.submap_resolution, config.match_range));
        for sub in active.iter_mut() {
            sub.field.insert(&hits);
            sub.inserted += 1;
        }
        // Graph node every `node_every` scans and at the last scan.
        let is_node = i % config.node_every == 0 || i + 1 == scans.len();
        if is_node {
            let node = nodes.len();
            match (node_scans.last(), nodes.last()) {
                (Some(&prev_scan), Some(prev_node)) => {
                    let z = frontend[prev_scan].inverse().compose(&pose);
                    let d = z.x.hypot(z.y);
                    let (st0, st1, sr0, sr1) = config.odom_sigma;
                    let st = st0 + st1 * d;
                    let sr = sr0 + sr1 * d + 0.05 * z.theta.abs();
                    edges.push(Edge { from: node - 1, to: node, measurement: z, information: [1.0 / (st * st), 1.0 / (st * st), 1.0 / (sr * sr)], huber: None });
                    nodes.push(prev_node.compose(&z));
                }
                _ => nodes.push(pose),
            }
            node_scans.push(i);
            if points.len() >= MIN_POINTS {
                let found = search_loops(&finished, &nodes, node, &points, driven_since_closure, i, config, &mut stats);
                for (sub, measurement, score) in found {
                    let (st, sr) = config.loop_sigma;
                    edges.push(Edge {
                        from: finished[sub].anchor_node,
                        to: node,
                        measurement,
                        information: [1.0 / (st * st), 1.0 / (st * st), 1.0 / (sr * sr)],
                        huber: Some(config.loop_huber),
                    });
                    closures.push(LoopClosure { scan: i, submap_first_scan: finished[sub].first_scan, score });
                    new_closures += 1;
                    driven_since_closure = 0.0;
                }
            }
            if new_closures > 0 && node >= last_optimised_node + config.optimise_every {
                graph::optimise(&mut nodes, &edges, 10);
                stats.optimisations += 1;
                new_closures = 0;
                last_optimised_node = node;
            }
        }
        // Finish the older submap once it holds 2 × submap_scans scans.
        if active.first().is_some_and(|a| a.inserted >= 2 * config.submap_scans) {
            let sub = active.remove(0);
            let anchor_node = node_scans.partition_point(|&s| s < sub.first_scan).min(node_scans.len() - 1);
            let anchor_scan = node_scans[anchor_node];
            let anchor_frontend = frontend[anchor_scan];
            let middle = (sub.first_scan + i) / 2;
            let middle_in_anchor = anchor_frontend.inverse().compose(&frontend[middle]);
            // Re-express the field in the anchor's frame by storing the anchor's front-end pose.
            finished.push(Finished { first_scan: sub.first_scan, anchor_node, anchor_frontend, middle_in_anchor, last_scan: i, pyramid: Pyramid::new(&sub.field, PYRAMID_DEPTH) });
        }
        progress.update(i + 1, scans.len());
    }
    stats.submaps = finished.len() + active.len();
    stats.nodes = nodes.len();
    if !closures.is_empty() {
        graph::optimise(&mut nodes, &edges, 30);
        stats.optimisations += 1;
    }
    stats.loop_closures = closures.len();
    // Millimetre refinement against the other passes' scans (see [`fine`]); after the progress
    // bar's last scan (fr079: about twice the front end's time in a release build).
    tracing::info!("{source}: refining {} graph nodes against other passes", nodes.len());
    let input = fine::Input { scans, node_scans: &node_scans, range: config.match_range, gap: 3 * config.submap_scans, huber: config.loop_huber };
    let fine = fine::run(&input, &mut nodes, &edges, &config.fine, &|n| interpolate(&frontend, &node_scans, n), &|p| deskew::with_poses(scans, p));
    Ok(SlamResult { poses: interpolate(&frontend, &node_scans, &nodes), loop_closures: closures, stats, fine })
}

/// Loop search for one node: nearest finished submaps first, each by branch and bound in a
/// window grown by the drift, then refined; returns (submap, anchor⁻¹·scan pose, score).
#[allow(clippy::too_many_arguments)]
fn search_loops(
    finished: &[Finished],
    nodes: &[Pose2],
    node: usize,
    points: &[[f64; 2]],
    driven: f64,
    scan: usize,
    config: &SlamConfig,
    stats: &mut SlamStats,
) -> Vec<(usize, Pose2, f64)> {
    let here = nodes[node];
    let window = Window {
        linear: (config.loop_window.0 + config.loop_window_growth.0 * driven).min(config.loop_window_max.0),
        angular: (config.loop_window.1 + config.loop_window_growth.1 * driven).min(config.loop_window_max.1),
    };
    let gap = 3 * config.submap_scans;
    let mut candidates: Vec<(f64, usize)> = finished
        .iter()
        .enumerate()
        .filter(|(_, f)| f.last_scan + gap < scan)
        .map(|(k, f)| (nodes[f.anchor_node].compose(&f.middle_in_anchor).distance_to(&here), k))
        .filter(|(d, _)| *d <= window.linear + 2.0)
        .collect();
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = Vec::new();
    for &(_, k) in candidates.iter().take(config.loop_candidates) {
        let sub = &finished[k];
        // Guess in the submap field's coordinates (the front-end frame the field was built in).
        let in_anchor = nodes[sub.anchor_node].inverse().compose(&here);
        let guess = sub.anchor_frontend.compose(&in_anchor);
        stats.loop_searches += 1;
        let Some(found) = bnb::search(&sub.pyramid, points, guess, window, config.loop_min_score) else { continue };
        let field = field_of(&sub.pyramid, config);
        let refined = scan_match::refine(&field, points, found.pose, (0.0, 0.0), 20);
        let moved = refined.pose.distance_to(&found.pose);
        if refined.score < config.loop_min_score || moved > 2.0 * config.submap_resolution {
            stats.loop_rejected += 1;
            continue;
        }
        out.push((k, sub.anchor_frontend.inverse().compose(&refined.pose), refined.score));
        break;
    }
    out
}

/// The finest pyramid level as a field, for refinement of a found match.
fn field_of(pyramid: &Pyramid, config: &SlamConfig) -> Field {
    let mut field = Field::new(config.submap_resolution, config.hit_sigma);
    field.resolution = pyramid.resolution;
    field.origin = pyramid.origin;
    field.width = pyramid.width;
    field.height = pyramid.height;
    field.cells = pyramid.levels[0].iter().map(|&v| v as f32 / 255.0).collect();
    field
}

/// Every scan's optimised pose: its front-end pose relative to the nodes before and after it,
/// blended by its place between them (so a correction spreads smoothly between nodes).
fn interpolate(frontend: &[Pose2], node_scans: &[usize], nodes: &[Pose2]) -> Vec<Pose2> {
    let mut out = Vec::with_capacity(frontend.len());
    for (i, fe) in frontend.iter().enumerate() {
        let k = node_scans.partition_point(|&s| s <= i).saturating_sub(1);
        let a = node_scans[k];
        let from_a = nodes[k].compose(&frontend[a].inverse().compose(fe));
        if a == i || k + 1 >= node_scans.len() {
            out.push(from_a);
            continue;
        }
        let b = node_scans[k + 1];
        let from_b = nodes[k + 1].compose(&frontend[b].inverse().compose(fe));
        let w = (i - a) as f64 / (b - a) as f64;
        let dth = wrap_angle(from_b.theta - from_a.theta);
        out.push(Pose2::new(from_a.x + w * (from_b.x - from_a.x), from_a.y + w * (from_b.y - from_a.y), wrap_angle(from_a.theta + w * dth)));
    }
    out
}
