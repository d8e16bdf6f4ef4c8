//! Oracle (issue 13): is the true pose the unique answer of a scan at all? For every scan of a
//! CARMEN log with `TRUEPOS` (or only those global localisation does not claim rightly), the
//! search's score at the truth is compared with the best lattice pose of the whole map that is a
//! distinct place (farther than `distinct_radius_m` or turned more than `distinct_angle_rad`
//! from the truth, the claim's own notion of "a different place, not a neighbour"): the exact
//! lattice maximum of the branch and bound with the truth's neighbourhood excluded, on the same
//! thinned points and the same score the search uses. The distinct candidates of the search are
//! also checked beam by beam, as the claim does, against the truth's beams.
//!
//! A scan where a far pose scores as well as the truth cannot be claimed by any honest method:
//! the count of the others is the honest ceiling of the data set.
//!
//! `cargo run -p perception --example global_oracle -- MAP.yaml LOG.clf [all|failed]` (from the repository root)
//! Prints one tab-separated line per scan on stdout and a summary on stderr.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a diagnostic: a failure is a message

use shared_types::carmen::{read_log, scans_with_truth};
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::geometry::wrap_angle;
use shared_types::map::load_map;

use perception::correlative::{Distinct, Exclusion, SearchWindow};
use perception::global::{one_per_cell, separation, GlobalLocalizer, GlobalParams, NotLocalized};
use perception::localize::{filtered_points, LocalizeParams, ScanGeometry};

/// Distinct places listed and checked beam by beam …
const LIST: usize = 400;
/// … each scoring at least this fraction of the best.
const WITHIN: f64 = 0.8;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (map, log) = (&args[1], &args[2]);
    let only_failed = args.get(3).is_none_or(|a| a == "failed");
    let perception: PerceptionConfig = config::load(std::path::Path::new("configs/perception.toml")).unwrap();
    let base_from_laser = config::load::<RobotConfig>(std::path::Path::new("configs/robot.toml")).unwrap().laser.base_from_laser();
    let (_, grid) = load_map(std::path::Path::new(map)).unwrap();
    let params = LocalizeParams::from(&perception);
    let g = GlobalParams::default();
    let mut global = GlobalLocalizer::new(&grid, params.clone(), base_from_laser, g).unwrap();
    let scans: Vec<_> = scans_with_truth(read_log(std::path::Path::new(log)).unwrap())
        .into_iter()
        .map(|(scan, truth)| (scan, truth.expect("TRUEPOS before the scan")))
        .collect();
    println!("scan\tpoints\tsearched\toutcome\ttruth_score\tfar_score\tfar_dx\tfar_dy\tfar_dtheta_deg\tfar_dist_m\ttruth_beams\tfar_beams_best\tsigmas\tlisted\tverdict");
    let (mut unique, mut alike, mut near) = (0, 0, 0);
    for (i, (scan, truth)) in scans.iter().enumerate() {
        let geometry = ScanGeometry { start_angle: scan.start_angle, angle_increment: scan.angle_increment, max_range: scan.max_range };
        let outcome = global.localize(&scan.ranges, &geometry).unwrap();
        let label = match &outcome.result {
            Ok(fix) if fix.pose.distance_to(truth) <= 0.05 && wrap_angle(fix.pose.theta - truth.theta).abs() <= 2f64.to_radians() => "success".to_string(),
            Ok(_) => "WRONG".to_string(),
            Err(NotLocalized::Ambiguous { .. }) => "ambiguous".to_string(),
            Err(NotLocalized::TooFewPoints { .. }) => "too-few".to_string(),
            Err(NotLocalized::RefinementRejected { .. }) => "refine-rejected".to_string(),
            Err(e) => e.to_string().chars().take(40).collect(),
        };
        if only_failed && label == "success" {
            continue;
        }
        let points = filtered_points(&scan.ranges, &geometry, &base_from_laser, &params.filters).unwrap();
        if points.is_empty() {
            println!("{i}\t0\t0\t{label}\t-\t-\t-\t-\t-\t-\t-\t-\t-\tno points");
            continue;
        }
        let sparse = one_per_cell(&points, g.search_spacing_m.max(global.matcher().grid().resolution()));
        let matcher = global.matcher();
        // The truth is no lattice pose: its neighbourhood's lattice best is what the search sees.
        let near_window = SearchWindow::around(*truth, 0.1, 3f64.to_radians());
        let near_best = matcher.best(&sparse, &near_window, 0.0).unwrap().0.map_or(0.0, |m| m.score);
        let truth_score = matcher.score(&sparse, *truth).max(near_best);
        let window = SearchWindow::whole_map(matcher.grid());
        let exclusion = Exclusion { centre: *truth, radius_m: g.distinct_radius_m, angle_rad: g.distinct_angle_rad };
        let (far, _) = matcher.best_excluding(&sparse, &window, 0.0, &exclusion).unwrap();
        let truth_beams = global.beams_at(*truth, &scan.ranges, &geometry);
        // The search's distinct candidates (the claim's list, without the score floors), those far
        // from the truth checked beam by beam: the best beams a distinct place shows.
        let distinct = Distinct { count: LIST, within: WITHIN, radius_m: g.distinct_radius_m, angle_rad: g.distinct_angle_rad };
        let (cands, _) = matcher.distinct_best(&sparse, &window, 0.0, &distinct).unwrap();
        let listed = cands.len();
        let far_beams = cands
            .iter()
            .filter(|m| !exclusion.contains(&m.pose))
            .map(|m| global.beams_at(m.pose, &scan.ranges, &geometry))
            .max_by(|a, b| a.agreement().total_cmp(&b.agreement()));
        let (fs, dx, dy, dth, dist) = far.map_or((0.0, 0.0, 0.0, 0.0, 0.0), |m| {
            let rel = truth.inverse().compose(&m.pose);
            (m.score, rel.x, rel.y, rel.theta.to_degrees(), m.pose.distance_to(truth))
        });
        let sig = far_beams.map_or(f64::NAN, |b| separation(&truth_beams, &b));
        // Beams decide where the score cannot (few points: many places put them on walls), but
        // only over a complete list: a full list may have left out a place as good.
        let verdict = if listed >= LIST {
            near += 1;
            "undecided (list full)"
        } else if sig < g.ambiguity_sigmas {
            alike += 1;
            "look-alike (beams)"
        } else if fs >= truth_score {
            unique += 1;
            "unique by beams (score ties)"
        } else {
            unique += 1;
            "unique"
        };
        println!(
            "{i}\t{}\t{}\t{label}\t{truth_score:.3}\t{fs:.3}\t{dx:.2}\t{dy:.2}\t{dth:.1}\t{dist:.2}\t{:.3}\t{:.3}\t{sig:.1}\t{listed}\t{verdict}",
            points.len(),
            sparse.len(),
            truth_beams.agreement(),
            far_beams.map_or(f64::NAN, |b| b.agreement())
        );
    }
    eprintln!("{log}: unique {unique}, undecided {near}, look-alike {alike}");
}
