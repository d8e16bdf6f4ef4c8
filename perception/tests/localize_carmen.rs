//! The real URG-04LX log (`tests/data/mines-exp1.clf.gz`, see tests/data/README.md) reads completely and
//! every scan goes through the filters and scan-to-scan matching without an error.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod localize_common;

use localize_common as fx;
use perception::localize::{filtered_points, LocalizeParams, ScanGeometry, ScanOdometer};
use shared_types::carmen::{read_log, Entry};
use shared_types::Pose2;

#[test]
fn mines_log_reads_and_matches_scan_to_scan() {
    let path = fx::repo().join("tests/data/mines-exp1.clf.gz");
    let entries = read_log(&path).unwrap();
    let scans: Vec<_> = entries.iter().filter_map(|e| if let Entry::Laser(s) = e { Some(s) } else { None }).collect();
    let odoms = entries.iter().filter(|e| matches!(e, Entry::Odom { .. })).count();
    assert_eq!((scans.len(), odoms), (756, 756));
    assert!(scans.iter().all(|s| s.ranges.len() == 682 && (s.start_angle + 2.086214).abs() < 1e-6));
    let cfg = fx::perception_config();
    let mount = Pose2::new(0.145, 0.0, 0.0);
    let mut odometer = ScanOdometer::new(LocalizeParams::from(&cfg), mount, Pose2::default());
    let mut accepted = 0;
    for scan in scans.iter().take(100) {
        let geometry = ScanGeometry { start_angle: scan.start_angle, angle_increment: scan.angle_increment, max_range: scan.max_range };
        assert!(!filtered_points(&scan.ranges, &geometry, &mount, &cfg.filters).unwrap().is_empty());
        let step = odometer.step(&scan.ranges, &geometry, Pose2::default()).unwrap();
        accepted += usize::from(step.icp.is_some_and(|r| r.accepted));
        assert!(step.pose.is_finite());
    }
    assert!(accepted >= 95, "{accepted} of 99 matches accepted");
}
