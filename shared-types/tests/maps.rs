//! map_server maps: the shipped lab map, a real Nav2 map, save → load, and malformed files.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::path::{Path, PathBuf};

use shared_types::map::{load_map, save_map, MapMode, OccupancyGrid, FREE, OCCUPIED, UNKNOWN};
use shared_types::Pose2;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Nav2's depot map, committed in `maps/` so that a clone alone runs this test.
fn nav2_depot() -> PathBuf {
    repo().join("maps/nav2-depot.yaml")
}

#[test]
fn lab_map_has_the_thesis_start_and_goal_free() {
    let (meta, grid) = load_map(&repo().join("maps/lab.yaml")).unwrap();
    assert_eq!(meta.resolution, 0.01);
    let (w, h) = grid.size_m();
    assert!(w >= 3.0 && h >= 5.0, "room {w} × {h} m");
    for (x, y) in [(0.5, 1.0), (2.0, 4.0)] {
        let (ix, iy) = grid.cell_of(x, y);
        assert_eq!(grid.get(ix, iy), Some(FREE), "({x}, {y}) is not free");
    }
    // Furniture blocks the straight line from start to goal (the path is non-trivial).
    let blocked = (0..=100).any(|k| {
        let s = k as f64 / 100.0;
        let (ix, iy) = grid.cell_of(0.5 + 1.5 * s, 1.0 + 3.0 * s);
        grid.get(ix, iy) == Some(OCCUPIED)
    });
    assert!(blocked, "the straight line from start to goal is free");
}

#[test]
fn nav2_depot_loads_as_map_server_reads_it() {
    let yaml = nav2_depot();
    let (meta, grid) = load_map(&yaml).unwrap();
    assert_eq!((grid.width, grid.height), (604, 307));
    assert_eq!(meta.resolution, 0.05);
    assert_eq!(meta.mode, MapMode::Trinary);
    // The image holds 170587 × 254, 5947 × 0 and 8894 × 205. With this YAML's free_thresh 0.25,
    // map_server and nav2 map_io read 205 (occupancy 1 − 205/255 = 0.196 < 0.25) as *free*:
    let (free, occupied, unknown) = grid.counts();
    assert_eq!((free, occupied, unknown), (170587 + 8894, 5947, 0));
}

#[test]
fn nav2_depot_grey_is_unknown_with_map_saver_thresholds() {
    let yaml = nav2_depot();
    // The same image with map_saver's free_thresh 0.196 gives the three classes the pixels were
    // written as: 170587 free, 5947 occupied, 8894 unknown.
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(yaml.with_extension("pgm"), dir.path().join("nav2-depot.pgm")).unwrap();
    let text = std::fs::read_to_string(&yaml).unwrap().replace("free_thresh: 0.25", "free_thresh: 0.196");
    std::fs::write(dir.path().join("depot.yaml"), text).unwrap();
    let (_, grid) = load_map(&dir.path().join("depot.yaml")).unwrap();
    assert_eq!(grid.counts(), (170587, 5947, 8894));
    // Row 0 is the bottom row of the image (map_server flips rows).
    let pgm = shared_types::map::read_pgm(&yaml.with_extension("pgm")).unwrap();
    let bottom_left = pgm.pixels[(pgm.height - 1) * pgm.width];
    let expected = match bottom_left { 254 => FREE, 0 => OCCUPIED, _ => UNKNOWN };
    assert_eq!(grid.get(0, 0), Some(expected));
}

#[test]
fn save_then_load_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    let mut grid = OccupancyGrid::filled(37, 23, 0.025, Pose2::new(-1.5, 2.25, 0.0), FREE);
    for i in 0..37 {
        grid.set(i, 0, OCCUPIED);
        grid.set(i, 22, UNKNOWN);
    }
    grid.set(5, 7, OCCUPIED);
    grid.set(30, 3, UNKNOWN);
    let yaml = dir.path().join("room.yaml");
    save_map(&yaml, &grid).unwrap();
    let (meta, loaded) = load_map(&yaml).unwrap();
    assert_eq!(loaded, grid);
    assert_eq!(meta.image, PathBuf::from("room.pgm"));
    // And the shipped lab map survives a round trip too.
    let (_, lab) = load_map(&repo().join("maps/lab.yaml")).unwrap();
    save_map(&dir.path().join("lab.yaml"), &lab).unwrap();
    assert_eq!(load_map(&dir.path().join("lab.yaml")).unwrap().1, lab);
}

#[test]
fn ascii_pgm_and_negate_and_scale_modes() {
    let dir = tempfile::tempdir().unwrap();
    // Top row 0 255, bottom row 128 200.
    std::fs::write(dir.path().join("m.pgm"), "P2\n# comment\n2 2\n255\n0 255\n128 200\n").unwrap();
    let yaml = |extra: &str| format!("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}");
    std::fs::write(dir.path().join("a.yaml"), yaml("negate: 0\n")).unwrap();
    let (_, g) = load_map(&dir.path().join("a.yaml")).unwrap();
    // Bottom row first: 128 → occupancy 0.498 unknown, 200 → 0.216 unknown; top: 0 occupied, 255 free.
    assert_eq!(g.cells, vec![UNKNOWN, UNKNOWN, OCCUPIED, FREE]);
    std::fs::write(dir.path().join("b.yaml"), yaml("negate: 1\n")).unwrap();
    let (_, g) = load_map(&dir.path().join("b.yaml")).unwrap();
    assert_eq!(g.cells, vec![UNKNOWN, OCCUPIED, FREE, OCCUPIED]);
    std::fs::write(dir.path().join("c.yaml"), yaml("negate: 0\nmode: scale\n")).unwrap();
    let (_, g) = load_map(&dir.path().join("c.yaml")).unwrap();
    // 128: ratio (0.498 − 0.196)/(0.65 − 0.196) = 0.665 → 1 + 98·0.665 = 66.
    assert_eq!(g.cells, vec![66, 5, OCCUPIED, FREE]);
    std::fs::write(dir.path().join("d.yaml"), yaml("negate: 0\nmode: raw\n")).unwrap();
    let (_, g) = load_map(&dir.path().join("d.yaml")).unwrap();
    assert_eq!(g.cells, vec![128u8 as i8, 200u8 as i8, 0, 255u8 as i8]);
}

fn write_map(dir: &Path, yaml: &str, pgm: &[u8]) -> PathBuf {
    std::fs::write(dir.join("bad.pgm"), pgm).unwrap();
    let path = dir.join("bad.yaml");
    std::fs::write(&path, yaml).unwrap();
    path
}

const GOOD_YAML: &str = "image: bad.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

#[test]
fn malformed_maps_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases: Vec<(String, Vec<u8>, &str)> = vec![
        (GOOD_YAML.into(), b"P5\n4 4\n255\n\x00\x00\x00".to_vec(), "truncated pixels"),
        (GOOD_YAML.into(), b"P7\n4 4\n255\n".to_vec(), "bad magic"),
        (GOOD_YAML.into(), b"P5\n2 2\n255\n\x00\x00\x00\x00\x00\x00".to_vec(), "wrong size"),
        (GOOD_YAML.replace("resolution: 0.05\n", ""), b"P5\n1 1\n255\n\x00".to_vec(), "missing field `resolution`"),
        (GOOD_YAML.replace("0.05", "-0.05"), b"P5\n1 1\n255\n\x00".to_vec(), "field `resolution`"),
        (GOOD_YAML.replace("origin: [0.0, 0.0, 0.0]", "origin: [0.0, 0.0]"), b"P5\n1 1\n255\n\x00".to_vec(), "origin"),
        (GOOD_YAML.replace("free_thresh: 0.196", "free_thresh: 0.9"), b"P5\n1 1\n255\n\x00".to_vec(), "above occupied_thresh"),
        (format!("{GOOD_YAML}resolutoin: 1\n"), b"P5\n1 1\n255\n\x00".to_vec(), "unknown field `resolutoin`"),
        ("image: [unclosed\n".into(), b"P5\n1 1\n255\n\x00".to_vec(), "malformed map YAML"),
        (GOOD_YAML.replace("bad.pgm", "missing.pgm"), b"P5\n1 1\n255\n\x00".to_vec(), "cannot read"),
    ];
    for (yaml, pgm, expected) in cases {
        let path = write_map(d, &yaml, &pgm);
        let e = load_map(&path).expect_err(expected);
        assert!(e.to_string().contains(expected), "expected `{expected}`, got: {e}");
        assert!(e.to_string().contains(d.to_str().unwrap()), "the error names no file: {e}");
    }
}
