//! The Freiburg relative-pose metric (Kümmerle et al. 2009) on hand-made trajectories: a perfect
//! estimate scores 0; a known error gives exactly that error; relations are read from a file.

use perception::slam::metric::{evaluate, read_relations, Relation};
use shared_types::Pose2;

fn truth() -> Vec<(f64, Pose2)> {
    (0..20).map(|k| {
        let t = 100.0 + k as f64 * 0.2;
        let a = k as f64 * 0.15;
        (t, Pose2::new(3.0 * a.cos(), 2.0 * a.sin(), a + 0.3))
    }).collect()
}

fn relations_of(traj: &[(f64, Pose2)]) -> Vec<Relation> {
    let mut out = Vec::new();
    for i in 0..traj.len() {
        for j in [i + 1, i + 5, i + 11] {
            if let Some(b) = traj.get(j) {
                out.push(Relation { t1: traj[i].0, t2: b.0, delta: traj[i].1.inverse().compose(&b.1) });
            }
        }
    }
    out
}

#[test]
fn a_perfect_trajectory_scores_zero_even_in_another_frame() {
    let truth = truth();
    let relations = relations_of(&truth);
    // Relative errors do not care where the map frame is: move the whole estimate.
    let shift = Pose2::new(-4.0, 7.5, 1.2);
    let estimate: Vec<(f64, Pose2)> = truth.iter().map(|(t, p)| (*t, shift.compose(p))).collect();
    let e = evaluate(&estimate, &relations);
    assert_eq!(e.relations_used, relations.len());
    assert_eq!(e.relations_missing, 0);
    assert!(e.trans_mean_m < 1e-12 && e.rot_mean_deg < 1e-9, "{e:?}");
}

#[test]
fn a_known_offset_gives_the_known_error() {
    let truth = truth();
    // One relation, the second pose off by 0.1 m sideways and 2° in its own frame.
    let rel = vec![Relation { t1: truth[3].0, t2: truth[8].0, delta: truth[3].1.inverse().compose(&truth[8].1) }];
    let mut estimate = truth.clone();
    estimate[8].1 = truth[8].1.compose(&Pose2::new(0.0, 0.1, 2f64.to_radians()));
    let e = evaluate(&estimate, &rel);
    assert!((e.trans_mean_m - 0.1).abs() < 1e-9, "{e:?}");
    assert!((e.rot_mean_deg - 2.0).abs() < 1e-9, "{e:?}");
    assert!((e.trans_sq_mean - 0.01).abs() < 1e-9);
    // Two relations, errors 0.1 and 0 → mean 0.05, std 0.05 (population).
    let rel2 = vec![rel[0], Relation { t1: truth[0].0, t2: truth[1].0, delta: truth[0].1.inverse().compose(&truth[1].1) }];
    let e = evaluate(&estimate, &rel2);
    assert!((e.trans_mean_m - 0.05).abs() < 1e-9 && (e.trans_std_m - 0.05).abs() < 1e-9, "{e:?}");
    assert!((e.rot_mean_deg - 1.0).abs() < 1e-9 && (e.rot_std_deg - 1.0).abs() < 1e-9, "{e:?}");
}

#[test]
fn a_stamp_not_in_the_trajectory_is_counted_not_guessed() {
    let truth = truth();
    let mut rel = relations_of(&truth);
    rel.push(Relation { t1: 5.0, t2: truth[0].0, delta: Pose2::default() });
    let e = evaluate(&truth, &rel);
    assert_eq!((e.relations_used, e.relations_missing), (rel.len() - 1, 1));
}

#[test]
fn relations_file_format_and_errors() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("r.relations");
    std::fs::write(&file, "1216.630413 1217.490267 0.407950 -0.016330 0.000000 0.000000 0.000000 -0.069620\n\n").unwrap();
    let r = read_relations(&file).unwrap();
    assert_eq!(r, vec![Relation { t1: 1216.630413, t2: 1217.490267, delta: Pose2::new(0.40795, -0.01633, -0.06962) }]);
    std::fs::write(&file, "1 2 3 4 5 6 7 8\n1 2 x 4 5 6 7 8\n").unwrap();
    let err = read_relations(&file).unwrap_err();
    assert_eq!(err.line, 2);
    assert!(err.to_string().contains("not numbers"), "{err}");
    std::fs::write(&file, "1 2 3\n").unwrap();
    assert!(read_relations(&file).unwrap_err().to_string().contains("expected 8 fields"));
}
