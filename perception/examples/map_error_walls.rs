//! Diagnostic (issue 12): where a built map's occupied cells in true free space come from, wall
//! by wall. The builder runs on a simulated drive (as `slam_vs_truth`); then, per true wall face
//! (an axis-aligned face of the true map, keyed by its normal and coordinate):
//! - the built occupied cells in true free space next to it, in the grid from the built poses and
//!   in the grid from the simulator's true poses drawn by the same grid code (pose error against
//!   grid error);
//! - every beam that truly ended on it: how far the built pose put its hit off the true pose's
//!   hit, along the face's normal (positive = into free space), by range and incidence.
//!
//! `cargo run --release -p perception --example map_error_walls -- DRIVE.mcap TRUE.yaml START_X,START_Y,START_θ`
//! (env `RES` grid m, default 0.02; `FINE_ROUNDS`; `FINE_ANCHOR=off|translation|full`).
#![allow(clippy::unwrap_used, clippy::expect_used)] // a diagnostic: a failure is a message

use std::collections::BTreeMap;
use std::path::Path;

use perception::slam::{compare, deskew, occupancy, SlamConfig};
use shared_types::map::{OccupancyGrid, FREE, OCCUPIED};
use shared_types::Pose2;

#[path = "shared/sim_truth.rs"]
mod sim_truth;
use sim_truth::at;

/// A true wall face: normal ('x' or 'y' axis, sign towards free space) and its coordinate (cm).
type Face = (char, i8, i64);

/// The nearest true face within `reach` cells of (x, y) (true frame) and the point's signed
/// distance from it along the face's normal (m, positive = in free space).
fn nearest_face(truth: &OccupancyGrid, x: f64, y: f64, reach: i64) -> Option<(Face, f64)> {
    let (cx, cy) = truth.cell_of(x, y);
    let r = truth.resolution;
    let mut best: Option<(f64, Face, f64)> = None;
    for iy in cy - reach..=cy + reach {
        for ix in cx - reach..=cx + reach {
            if truth.get(ix, iy) != Some(OCCUPIED) {
                continue;
            }
            let (ox, oy) = truth.cell_center(ix, iy);
            for (dx, dy) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                if truth.get(ix + dx, iy + dy) != Some(FREE) {
                    continue;
                }
                // The face between the two cells: a segment half a cell from the centre.
                let (fx, fy) = (ox + 0.5 * r * dx as f64, oy + 0.5 * r * dy as f64);
                let (along, normal, face) = if dx != 0 {
                    ((y - fy).abs(), (x - fx) * dx as f64, ('x', dx as i8, (fx * 100.0).round() as i64))
                } else {
                    ((x - fx).abs(), (y - fy) * dy as f64, ('y', dy as i8, (fy * 100.0).round() as i64))
                };
                let d = normal.abs().max(0.0).hypot((along - 0.5 * r).max(0.0));
                if best.is_none_or(|b| d < b.0) {
                    best = Some((d, face, normal));
                }
            }
        }
    }
    best.map(|(_, f, n)| (f, n))
}

fn in_free_by_face(grid: &OccupancyGrid, truth: &OccupancyGrid, true_from_built: &Pose2) -> BTreeMap<Face, usize> {
    let mut out = BTreeMap::new();
    for iy in 0..grid.height as i64 {
        for ix in 0..grid.width as i64 {
            if grid.get(ix, iy) != Some(OCCUPIED) {
                continue;
            }
            let (bx, by) = grid.cell_center(ix, iy);
            let (x, y) = true_from_built.transform_point(bx, by);
            let (tx, ty) = truth.cell_of(x, y);
            if truth.get(tx, ty) != Some(FREE) {
                continue;
            }
            let face = nearest_face(truth, x, y, 6).map_or(('?', 0, 0), |f| f.0);
            *out.entry(face).or_default() += 1;
        }
    }
    out
}

#[derive(Default)]
struct Offsets {
    n: usize,
    sum: f64,
    sum2: f64,
    over_5mm: usize,
}

impl Offsets {
    fn add(&mut self, d: f64) {
        self.n += 1;
        self.sum += d;
        self.sum2 += d * d;
        self.over_5mm += usize::from(d > 0.005);
    }
    fn show(&self) -> String {
        if self.n == 0 {
            return "-".into();
        }
        let mean = self.sum / self.n as f64;
        let sd = (self.sum2 / self.n as f64 - mean * mean).max(0.0).sqrt();
        format!("{:5} beams {:+5.1}±{:4.1} mm, >5 mm {:4.1} %", self.n, 1e3 * mean, 1e3 * sd, 100.0 * self.over_5mm as f64 / self.n as f64)
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (mcap, true_map) = (Path::new(&args[1]), Path::new(&args[2]));
    let s: Vec<f64> = args[3].split(',').map(|v| v.parse().unwrap()).collect();
    let start = Pose2::new(s[0], s[1], s[2]);
    let env = |k: &str, d: f64| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    let mut c = SlamConfig::for_resolution(env("RES", 0.02));
    c.fine.rounds = env("FINE_ROUNDS", c.fine.rounds as f64) as usize;
    if let Ok(v) = std::env::var("FINE_ANCHOR") {
        c.fine.anchor = match v.as_str() { "off" => perception::slam::fine::Anchor::Off, "translation" => perception::slam::fine::Anchor::Translation, _ => perception::slam::fine::Anchor::Full };
    }
    let truth = sim_truth::read(mcap);
    assert!(truth.len() > 2, "no sim/truth in {}", mcap.display());
    let (scans, _) = perception::slam::mcap_input::scans_from_recording(mcap, Pose2::default()).unwrap();
    let result = perception::slam::build(&scans, &c, "drive", &mut |_: usize, _: usize| {}).unwrap();
    let built = &result.poses;
    let true_from_built = start.compose(&built[0].inverse());
    let built_from_true = true_from_built.inverse();
    let true_poses: Vec<Pose2> = scans.iter().map(|s| at(&truth, (s.stamp * 1e9) as u64)).collect();
    let truth_in_built: Vec<Pose2> = true_poses.iter().map(|p| built_from_true.compose(p)).collect();
    let (_, truth_grid) = shared_types::map::load_map(true_map).unwrap();
    let (built_scans, true_scans) = (deskew::with_poses(&scans, built), deskew::with_poses(&scans, &truth_in_built));
    let grid_b = occupancy::grid(&built_scans, built, c.resolution, c.match_range).unwrap();
    let grid_t = occupancy::grid(&true_scans, &truth_in_built, c.resolution, c.match_range).unwrap();
    let (fb, ft) = (compare::compare(&grid_b, &truth_grid, true_from_built, 2.0), compare::compare(&grid_t, &truth_grid, true_from_built, 2.0));
    println!("built poses: in free {:.2} % ({} of {}), coverage {:.1} %", 100.0 * fb.occupied_in_free, fb.built_occupied_in_free, fb.built_occupied, 100.0 * fb.wall_coverage);
    println!("true poses:  in free {:.2} % ({} of {}), coverage {:.1} %", 100.0 * ft.occupied_in_free, ft.built_occupied_in_free, ft.built_occupied, 100.0 * ft.wall_coverage);
    println!("fine: {}", serde_json::to_string(&result.fine).unwrap());
    // The figure's sensitivity to the alignment alone: cell centres that fall on a true cell
    // boundary flip with a hair's shift.
    for (dx, dy) in [(1e-4, 0.0), (-1e-4, 0.0), (0.0, 1e-4), (0.0, -1e-4)] {
        let shift = Pose2::new(dx, dy, 0.0).compose(&true_from_built);
        let f = compare::compare(&grid_t, &truth_grid, shift, 2.0);
        println!("true-pose grid, alignment shifted ({:+.1}, {:+.1}) mm: in free {:.2} %", 1e3 * dx, 1e3 * dy, 100.0 * f.occupied_in_free);
    }
    // The re-anchoring fit of the first scans against the later scans, with the built poses and
    // with the true ones: is the fit itself biased?
    let node_scans: Vec<usize> = (0..scans.len()).filter(|i| i % c.node_every == 0 || i + 1 == scans.len()).collect();
    for (name, poses, sc) in [("built", built, &built_scans), ("true", &truth_in_built, &true_scans)] {
        let input = perception::slam::fine::Input { scans: sc, node_scans: &node_scans, range: c.match_range, gap: 3 * c.submap_scans, huber: c.loop_huber };
        match perception::slam::fine::anchor(&input, poses, &c.fine) {
            Ok(fit) => println!("first-scan fit on the {name} poses: {:+.2} mm, {:+.2} mm, {:+.4}°", 1e3 * (fit.x - poses[0].x), 1e3 * (fit.y - poses[0].y), (fit.theta - poses[0].theta).to_degrees()),
            Err(e) => println!("first-scan fit on the {name} poses refused: {e}"),
        }
    }
    let (by_b, by_t) = (in_free_by_face(&grid_b, &truth_grid, &true_from_built), in_free_by_face(&grid_t, &truth_grid, &true_from_built));
    // Beams by the face they truly ended on: the built hit's normal offset from the true hit.
    let mut offsets: BTreeMap<Face, Offsets> = BTreeMap::new();
    let mut by_kind: BTreeMap<(Face, &'static str), Offsets> = BTreeMap::new();
    let mut by_pass: BTreeMap<(Face, usize), Offsets> = BTreeMap::new();
    for (i, (sb, st)) in built_scans.iter().zip(&true_scans).enumerate() {
        let (pb, pt) = (true_from_built.compose(&built[i]), true_poses[i]);
        let laser = pt.compose(&st.base_from_laser);
        for (qb, qt) in sb.points.iter().zip(&st.points) {
            if qt[0].hypot(qt[1]) > c.match_range {
                continue;
            }
            let (tx, ty) = pt.transform_point(qt[0], qt[1]);
            let (bx, by) = pb.transform_point(qb[0], qb[1]);
            let Some((face, normal)) = nearest_face(&truth_grid, tx, ty, 3) else { continue };
            if normal.abs() > 0.04 {
                continue;
            }
            let n = if face.0 == 'x' { (f64::from(face.1), 0.0) } else { (0.0, f64::from(face.1)) };
            let d = (bx - tx) * n.0 + (by - ty) * n.1;
            // Incidence: the beam's angle from the face's normal.
            let (rx, ry) = (tx - laser.x, ty - laser.y);
            let range = rx.hypot(ry);
            let cos = (-(rx * n.0 + ry * n.1) / range).clamp(-1.0, 1.0);
            let kind = match (cos.acos().to_degrees() > 60.0, range > 2.0) {
                (true, true) => "grazing>60°, >2 m",
                (true, false) => "grazing>60°, <2 m",
                (false, true) => "steep<60°, >2 m",
                (false, false) => "steep<60°, <2 m",
            };
            offsets.entry(face).or_default().add(d);
            by_kind.entry((face, kind)).or_default().add(d);
            by_pass.entry((face, i / 100)).or_default().add(d);
        }
    }
    let mut faces: Vec<Face> = by_b.keys().chain(by_t.keys()).copied().collect();
    faces.sort();
    faces.dedup();
    println!("face (normal, cm): in-free cells built / true-pose grid; beams' built-minus-true offset along the normal");
    for face in faces {
        println!("{}{}{:5}: {:3} / {:3}   {}", if face.1 > 0 { '+' } else { '-' }, face.0, face.2, by_b.get(&face).copied().unwrap_or(0), by_t.get(&face).copied().unwrap_or(0), offsets.get(&face).map_or("-".into(), Offsets::show));
        for ((f, kind), o) in by_kind.range((face, "")..) {
            if *f != face {
                break;
            }
            println!("        {kind:18} {}", o.show());
        }
        let passes: Vec<String> = by_pass.range((face, 0)..).take_while(|((f, _), _)| *f == face).filter(|(_, o)| o.n >= 50).map(|((_, k), o)| format!("{}-{}: {:+.1}", 100 * k, 100 * k + 99, 1e3 * o.sum / o.n as f64)).collect();
        println!("        by scan: {}", passes.join(", "));
    }
}
