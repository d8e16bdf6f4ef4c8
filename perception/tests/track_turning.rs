//! Tracking while turning in place (issues 13/17): 32 scans of soak seed 1 run 12 (depot, main
//! 7788430) turning at up to 0.26 rad/s, with rt-loop's odometry and the simulator's truth
//! (`tests/data/turning_depot.txt.gz`, written by `examples/turn_guess.rs --export 71.4 75.0`).
//! The scans go through the pipeline as `perception run` feeds them: the guess from
//! `OdomHistory::tracking_guess` over the odometry heard by the time the scan was picked up, the
//! accepted fix as the next one's start.
//!
//! On main the guess was the model pose at the stamp: in these scans a median 0.14 rad from the
//! truth; the matches, fitted to the skewed sweep, 0.012 rad. Both numbers are in the file (the
//! recorded guess and fix) and checked here too, so the test shows what it mends.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use std::io::Read as _;
use std::path::Path;

use perception::localize::ScanGeometry;
use perception::odom_history::OdomHistory;
use perception::pipeline::{Pipeline, ScanInput};
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::geometry::wrap_angle;
use shared_types::map::load_map;
use shared_types::{Pose2, Stamp};

struct Scan {
    stamp: u64,
    picked: u64,
    geometry: ScanGeometry,
    truth: Pose2,
    recorded_guess: Pose2,
    recorded_fix: Option<Pose2>,
    ranges: Vec<u16>,
}

fn pose(words: &[&str]) -> Pose2 {
    let v: Vec<f64> = words.iter().map(|w| w.parse().unwrap()).collect();
    Pose2::new(v[0], v[1], v[2])
}

/// A stamp (ns) and a pose.
type Stamped = (u64, Pose2);

/// (start fix stamp and pose, odometry, scans).
fn load() -> (Stamped, Vec<Stamped>, Vec<Scan>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/turning_depot.txt.gz");
    let mut text = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(&path).unwrap()).read_to_string(&mut text).unwrap();
    let (mut start, mut odom, mut scans) = (None, Vec::new(), Vec::<Scan>::new());
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w[0] {
            "start" => start = Some((w[1].parse().unwrap(), pose(&w[2..5]))),
            "odom" => odom.push((w[1].parse().unwrap(), pose(&w[2..5]))),
            "scan" => scans.push(Scan {
                stamp: w[1].parse().unwrap(),
                picked: w[2].parse().unwrap(),
                geometry: ScanGeometry { start_angle: w[3].parse().unwrap(), angle_increment: w[4].parse().unwrap(), max_range: 0.0 },
                truth: Pose2::default(),
                recorded_guess: Pose2::default(),
                recorded_fix: None,
                ranges: Vec::new(),
            }),
            "truth" => scans.last_mut().unwrap().truth = pose(&w[1..4]),
            "recorded" => {
                let s = scans.last_mut().unwrap();
                s.recorded_guess = pose(&w[1..4]);
                s.recorded_fix = (w[4] != "none").then(|| pose(&w[4..7]));
            }
            "ranges" => scans.last_mut().unwrap().ranges = w[1..].iter().map(|r| r.parse().unwrap()).collect(),
            other => panic!("{}: unknown line kind {other}", path.display()),
        }
    }
    (start.unwrap(), odom, scans)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn dtheta(a: &Pose2, b: &Pose2) -> f64 {
    wrap_angle(a.theta - b.theta).abs()
}

#[test]
fn turning_in_place_the_guess_and_the_match_follow_the_truth() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let config: PerceptionConfig = config::load(&repo.join("configs/fast/perception.toml")).unwrap();
    let robot: RobotConfig = config::load(&repo.join("configs/fast/robot.toml")).unwrap();
    let (_, grid) = load_map(&repo.join("maps/nav2-depot.yaml")).unwrap();
    let mut pipeline = Pipeline::new(&grid, &config, &robot).unwrap();
    let ((start_stamp, start_pose), odom, scans) = load();
    assert_eq!(scans.len(), 32);

    let mut history = OdomHistory::new(5.0);
    let mut next = 0;
    let mut tracked = Some((Stamp::from_nanos(start_stamp), start_pose));
    let (mut guess_err, mut fix_err, mut old_guess_err, mut old_fix_err) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut fixes = 0;
    for scan in &scans {
        // What perception had heard from rt-loop when it picked the scan up.
        while odom.get(next).is_some_and(|(t, _)| *t <= scan.picked) {
            history.push(Stamp::from_nanos(odom[next].0), odom[next].1);
            next += 1;
        }
        let stamp = Stamp::from_nanos(scan.stamp);
        let guess = history.tracking_guess(stamp, tracked, 0.25).unwrap();
        let input = ScanInput { ranges_mm: &scan.ranges, geometry: scan.geometry, scan_stamp: stamp, guess, path_index: 0 };
        let result = pipeline.process(&input);
        // This stretch turns throughout but starts and ends slowly: judge the fast part.
        let turning = dtheta(&scan.recorded_guess, &scan.truth) > 0.1;
        if let Some(fix) = result.pose_fix {
            fixes += 1;
            tracked = Some((stamp, fix));
            // Nothing accepted far off: the quality gate's 5 cm.
            assert!(fix.distance_to(&scan.truth) < 0.05 && dtheta(&fix, &scan.truth) < 0.035, "scan {}: fix {fix:?}, truth {:?}", scan.stamp, scan.truth);
            if turning {
                fix_err.push(dtheta(&fix, &scan.truth));
            }
        }
        if turning {
            guess_err.push(dtheta(&guess, &scan.truth));
            old_guess_err.push(dtheta(&scan.recorded_guess, &scan.truth));
            if let Some(f) = scan.recorded_fix {
                old_fix_err.push(dtheta(&f, &scan.truth));
            }
        }
    }
    let (guess, fix, old_guess, old_fix) = (median(guess_err.clone()), median(fix_err.clone()), median(old_guess_err), median(old_fix_err));
    eprintln!("turning scans {}: guess Δθ median {guess:.4} rad (main {old_guess:.4}), fix Δθ median {fix:.4} (main {old_fix:.4}); fixes {fixes}/{}", guess_err.len(), scans.len());
    // The recorded run shows the finding: the model pose is far ahead, the skewed match off.
    assert!(guess_err.len() >= 20, "{} turning scans", guess_err.len());
    assert!(old_guess > 0.1 && old_fix > 0.01, "main's numbers: guess {old_guess}, fix {old_fix}");
    // Mended: the guess from the last fix and the model's motion, the match de-skewed.
    assert!(guess < 0.03, "guess Δθ median {guess}");
    assert!(fix < 0.006, "fix Δθ median {fix}");
    assert_eq!(fixes, scans.len(), "every scan matched");
}
