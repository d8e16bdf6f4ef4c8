//! The relative-pose error of Kümmerle et al., "On measuring the accuracy of SLAM algorithms"
//! (Autonomous Robots 2009), eq. (2): for each ground-truth relation δ*_ij between the poses at
//! two stamps, δ_ij = x_i⁻¹ ∘ x_j from the estimate and ε = δ_ij ⊖ δ*_ij = δ*_ij⁻¹ ∘ δ_ij; the
//! translational and rotational parts are averaged separately (mean, std, and of their squares).

use std::path::{Path, PathBuf};

use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

/// One ground-truth relation (`t1 t2 x y z roll pitch yaw`; z, roll, pitch ignored in 2-D).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relation {
    /// Stamp of the first pose (s).
    pub t1: f64,
    /// Stamp of the second pose (s).
    pub t2: f64,
    /// Motion from pose 1 to pose 2 in pose 1's frame.
    pub delta: Pose2,
}

/// A relations file that cannot be read.
#[derive(Debug, thiserror::Error)]
#[error("{}:{line}: {reason}", file.display())]
pub struct RelationsError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line (0: the file itself).
    pub line: usize,
    /// What is wrong.
    pub reason: String,
}

/// Reads a relations file (blank lines and `#` comments skipped; any other bad line is an error).
pub fn read_relations(path: &Path) -> Result<Vec<Relation>, RelationsError> {
    let err = |line, reason: String| RelationsError { file: path.to_path_buf(), line, reason };
    let text = std::fs::read_to_string(path).map_err(|e| err(0, format!("cannot read: {e}")))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|t| t.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| err(i + 1, format!("not numbers: `{line}`")))?;
        if v.len() != 8 {
            return Err(err(i + 1, format!("expected 8 fields (t1 t2 x y z roll pitch yaw), found {}", v.len())));
        }
        out.push(Relation { t1: v[0], t2: v[1], delta: Pose2::new(v[2], v[3], v[7]) });
    }
    if out.is_empty() {
        return Err(err(0, "no relations".into()));
    }
    Ok(out)
}

/// The error statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct ErrorStats {
    /// Mean |ε_trans| (m).
    pub trans_mean_m: f64,
    /// Standard deviation of |ε_trans| (m).
    pub trans_std_m: f64,
    /// Mean |ε_rot| (deg).
    pub rot_mean_deg: f64,
    /// Standard deviation of |ε_rot| (deg).
    pub rot_std_deg: f64,
    /// Mean |ε_trans|² (m²).
    pub trans_sq_mean: f64,
    /// Standard deviation of |ε_trans|² (m²).
    pub trans_sq_std: f64,
    /// Mean |ε_rot|² (deg²).
    pub rot_sq_mean: f64,
    /// Standard deviation of |ε_rot|² (deg²).
    pub rot_sq_std: f64,
    /// Relations whose two stamps are both in the trajectory.
    pub relations_used: usize,
    /// Relations with a stamp not in the trajectory.
    pub relations_missing: usize,
}

fn mean_std(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// Stamps match when within 1 µs (the log prints 6 decimals).
const STAMP_TOLERANCE_S: f64 = 1e-6;

/// Evaluates `trajectory` (stamp, pose) against `relations`.
pub fn evaluate(trajectory: &[(f64, Pose2)], relations: &[Relation]) -> ErrorStats {
    let mut sorted: Vec<(f64, Pose2)> = trajectory.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let find = |t: f64| -> Option<Pose2> {
        let i = sorted.partition_point(|(s, _)| *s < t - STAMP_TOLERANCE_S);
        sorted.get(i).filter(|(s, _)| (s - t).abs() <= STAMP_TOLERANCE_S).map(|(_, p)| *p)
    };
    let (mut trans, mut rot) = (Vec::new(), Vec::new());
    let mut missing = 0;
    for rel in relations {
        let (Some(a), Some(b)) = (find(rel.t1), find(rel.t2)) else {
            missing += 1;
            continue;
        };
        let estimate = a.inverse().compose(&b);
        let e = rel.delta.inverse().compose(&estimate);
        trans.push(e.x.hypot(e.y));
        rot.push(wrap_angle(e.theta).abs().to_degrees());
    }
    let sq = |v: &[f64]| v.iter().map(|x| x * x).collect::<Vec<_>>();
    let (trans_mean_m, trans_std_m) = mean_std(&trans);
    let (rot_mean_deg, rot_std_deg) = mean_std(&rot);
    let (trans_sq_mean, trans_sq_std) = mean_std(&sq(&trans));
    let (rot_sq_mean, rot_sq_std) = mean_std(&sq(&rot));
    ErrorStats {
        trans_mean_m,
        trans_std_m,
        rot_mean_deg,
        rot_std_deg,
        trans_sq_mean,
        trans_sq_std,
        rot_sq_mean,
        rot_sq_std,
        relations_used: trans.len(),
        relations_missing: missing,
    }
}
