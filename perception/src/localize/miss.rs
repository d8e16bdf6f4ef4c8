//! Why a tracked scan gave no pose fix (issue 18), in the kinds the LOST rule tells apart:
//! evidence against the pose, or only a lack of evidence for it.

use super::refine::Rejection;

/// Why a scan gave no pose fix, in the two kinds the LOST rule tells apart (issue 18).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Miss {
    /// Fewer than 3 points were left to match.
    NoPoints,
    /// The quality gate rejected the match.
    Rejected(Rejection),
    /// The gate rejected the match for its residuals, but fewer points matched than the gate
    /// needs: no evidence either way (the depot's open floor: RMS 15–25 mm on 46–48 points, all
    /// near the map, between scans rejected for their 46–49 points).
    Weak {
        /// Why the gate rejected it.
        rejection: Rejection,
        /// Points matched.
        inliers: usize,
    },
    /// The gate accepted the match, but the map explains less than `[icp] min_inlier_ratio` of
    /// the whole scan (the fraction explained).
    Unexplained(f64),
    /// The match was rejected for its residuals or inliers, or explains too little of the scan,
    /// yet hardly a beam passed through a wall of the map at the guess or the match (fewer
    /// than `MAX_THROUGH_FRACTION` of the points): what the map does not explain lies short of its
    /// walls, unknown objects occluding them, which cannot contradict the map (issue 13 soak:
    /// boxes in view, true error 1 cm, "residual RMS 15.7 mm too high" three times: LOST).
    Occluded {
        /// The gate's reason; `None` when the gate accepted but the map explained too little.
        rejection: Option<Rejection>,
        /// The fraction of the whole scan the map explained at the match.
        explained: f64,
        /// The fraction of the points beyond a mapped wall (at the better of guess and match).
        through_walls: f64,
    },
}

impl Miss {
    /// The scan contradicts the map at the match (see [`Rejection::contradicts_map`]); otherwise
    /// it only lacks the evidence to pin the pose.
    pub fn contradicts_map(&self) -> bool {
        match self {
            Miss::NoPoints => false,
            Miss::Rejected(r) => r.contradicts_map(),
            Miss::Weak { .. } => false,
            Miss::Unexplained(_) => true,
            Miss::Occluded { .. } => false,
        }
    }
}

impl std::fmt::Display for Miss {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Miss::NoPoints => write!(f, "fewer than 3 points to match"),
            Miss::Rejected(r) => write!(f, "{r}"),
            Miss::Weak { rejection, inliers } => write!(f, "{rejection} (on only {inliers} matched points)"),
            Miss::Unexplained(e) => write!(f, "the map explains only {:.0} % of the scan", e * 1e2),
            Miss::Occluded { rejection, explained, through_walls } => {
                match rejection {
                    Some(r) => write!(f, "{r}")?,
                    None => write!(f, "the map explains only {:.0} % of the scan", explained * 1e2)?,
                }
                write!(f, ", but only {:.1} % of the beams pass through a mapped wall: occluded, not contradicting the map", through_walls * 1e2)
            }
        }
    }
}
