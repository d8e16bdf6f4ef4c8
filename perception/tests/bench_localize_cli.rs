//! `perception bench localize` end to end on the committed 3-scan `sim dataset` log of the Nav2
//! depot (`tests/data/global_depot.clf`, with TRUEPOS): every scan is either accepted or rejected,
//! the "right" counts (`converged`, `within_2cm`) are over accepted scans only and nested as they
//! must be, ICP's own flag is `icp_converged`, and `--metric` is a closed set shown in the error.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::{Command, Output};

fn bench(extra: &[&str]) -> Output {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    Command::new(env!("CARGO_BIN_EXE_perception"))
        .current_dir(&repo)
        .args(["bench", "localize", "--map", "maps/nav2-depot.yaml", "--log", "perception/tests/data/global_depot.clf", "--json"])
        .args(["--config", "configs/perception.toml", "--robot", "configs/robot.toml"])
        .args(extra)
        .output()
        .unwrap()
}

fn report(extra: &[&str]) -> serde_json::Value {
    let out = bench(extra);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn count(report: &serde_json::Value, key: &str) -> u64 {
    report[key].as_u64().unwrap_or_else(|| panic!("no count `{key}` in {report}"))
}

#[test]
fn accepted_and_rejected_scans_are_counted_apart_and_right_is_judged_against_the_truth() {
    // From the true pose itself: what is accepted must be right.
    let r = report(&["--perturb", "0,0"]);
    assert_eq!(count(&r, "scans"), 3);
    assert_eq!(count(&r, "accepted") + count(&r, "rejected"), 3, "{r}");
    assert!(count(&r, "converged") <= count(&r, "within_2cm"), "{r}");
    assert!(count(&r, "within_2cm") <= count(&r, "accepted"), "{r}");
    assert_eq!(count(&r, "accepted_wrong_5cm"), 0, "{r}");
    assert!(r.get("icp_converged").is_some(), "{r}");
    assert!(r.get("accepted_wrong_5cm_fraction").is_some() && r.get("within_2cm_fraction").is_some(), "{r}");
    // Far off guesses: whatever is accepted is still judged against the truth, and the error
    // figures cover accepted scans only (null when none was accepted).
    let far = report(&["--perturb", "1.5,60"]);
    assert_eq!(count(&far, "accepted") + count(&far, "rejected"), 3, "{far}");
    if count(&far, "accepted") == 0 {
        assert!(far["trans_err_m_median"].is_null(), "{far}");
    }
    assert!(count(&far, "converged") <= count(&far, "accepted"), "{far}");
}

#[test]
fn metric_is_a_closed_set() {
    let out = bench(&["--metric", "point-to-plane"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("point-to-line") && stderr.contains("point-to-point"), "{stderr}");
}
