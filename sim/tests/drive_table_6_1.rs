//! `sim drive` reproduces thesis Table 6-1 (§3): for each duty, driven until the encoders report
//! 0.95 / 1.95 / 2.95 m, the true distance is the table's tape-measure value within ±3 cm.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::process::Command;

use sim::efficiency::TABLE_6_1;

fn drive(duty: f64, encoder: f64) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_sim")).current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .args(["drive", "--duty", &duty.to_string(), "--encoder-distance", &encoder.to_string(), "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn all_eighteen_rows_within_three_centimetres() {
    let mut worst: f64 = 0.0;
    for (duty, runs) in TABLE_6_1 {
        for (encoder, real) in runs {
            let r = drive(duty, encoder);
            let true_m = r["true_distance_m"].as_f64().unwrap();
            let enc_m = r["encoder_distance_m"].as_f64().unwrap();
            let lateral = r["lateral_m"].as_f64().unwrap();
            assert_eq!(r["duty"].as_f64(), Some(duty));
            assert!((enc_m - encoder).abs() < 0.001, "duty {duty}: encoders {enc_m} at rest for {encoder}");
            assert!((true_m - real).abs() <= 0.03, "duty {duty}, encoders {encoder} m: true {true_m:.4} m, table {real} m");
            assert!(lateral.abs() < 0.1, "duty {duty}: lateral {lateral}");
            worst = worst.max((true_m - real).abs());
        }
    }
    println!("worst |true − table| = {:.1} mm", worst * 1000.0);
}

#[test]
fn bad_duty_is_refused_with_a_reason() {
    let out = Command::new(env!("CARGO_BIN_EXE_sim")).current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).args(["drive", "--duty", "0.6", "--encoder-distance", "1"]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("duty 0.6") && err.contains("forward"), "{err}");
}
