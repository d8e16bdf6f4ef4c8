//! Multi-resolution branch-and-bound correlative scan matching (Hess et al., ICRA 2016, §V,
//! Algorithm 3): every pose in a window (±translation, ±rotation) is scored exactly at the finest
//! level, but whole 2^h × 2^h blocks of translations are pruned by their max-pyramid bound.
//! Used for loop closures, where the drift makes the window too large for local refinement.
//! (A reusable matcher is being built in `correlative/` on another branch; this one is the
//! SLAM back end's until then.)

use shared_types::Pose2;

use super::field::Pyramid;

/// The search window around a guess.
#[derive(Debug, Clone, Copy)]
pub struct Window {
    /// Half-width of the translation window (m).
    pub linear: f64,
    /// Half-width of the rotation window (rad).
    pub angular: f64,
}

/// The best pose found and its score (mean field value, [0, 1]).
#[derive(Debug, Clone, Copy)]
pub struct Found {
    /// Pose of the scan frame in the pyramid's frame.
    pub pose: Pose2,
    /// Mean finest-level score.
    pub score: f64,
}

struct Candidate {
    angle: usize,
    ox: i64,
    oy: i64,
    score: u32,
}

/// Best pose of `points` (scan frame) in the window around `guess`, if one scores at least
/// `min_score`. Points beyond `max_range` (m) should be dropped by the caller; the angular step
/// follows from the farthest point so that no point moves more than one cell between angles.
pub fn search(pyramid: &Pyramid, points: &[[f64; 2]], guess: Pose2, window: Window, min_score: f64) -> Option<Found> {
    if points.is_empty() || pyramid.levels.is_empty() {
        return None;
    }
    let res = pyramid.resolution;
    let far = points.iter().map(|p| p[0].hypot(p[1])).fold(res, f64::max);
    let step = (1.0 - res * res / (2.0 * far * far)).clamp(-1.0, 1.0).acos().max(1e-4);
    let n_angles = (window.angular / step).ceil() as i64;
    let n_lin = (window.linear / res).ceil() as i64;
    let depth = pyramid.levels.len();
    // Discretised points per angle, relative to the guess translation.
    let (gx, gy) = ((guess.x - pyramid.origin[0]) / res, (guess.y - pyramid.origin[1]) / res);
    let scans: Vec<Vec<(i64, i64)>> = (-n_angles..=n_angles)
        .map(|k| {
            let theta = guess.theta + k as f64 * step;
            let (s, c) = theta.sin_cos();
            points
                .iter()
                .map(|p| (((c * p[0] - s * p[1]) / res + gx).floor() as i64, ((s * p[0] + c * p[1]) / res + gy).floor() as i64))
                .collect()
        })
        .collect();
    let score_at = |level: usize, c: &Candidate| -> u32 {
        scans[c.angle].iter().map(|&(x, y)| pyramid.at(level, x + c.ox, y + c.oy) as u32).sum()
    };
    let min_total = (min_score * 255.0 * points.len() as f64).ceil() as u32;
    let top = depth - 1;
    let block = 1i64 << top;
    let mut roots = Vec::new();
    for angle in 0..scans.len() {
        let mut ox = -n_lin;
        while ox <= n_lin {
            let mut oy = -n_lin;
            while oy <= n_lin {
                let mut c = Candidate { angle, ox, oy, score: 0 };
                c.score = score_at(top, &c);
                if c.score >= min_total {
                    roots.push(c);
                }
                oy += block;
            }
            ox += block;
        }
    }
    roots.sort_unstable_by_key(|c| std::cmp::Reverse(c.score));
    let mut best: Option<Candidate> = None;
    let mut best_score = min_total.saturating_sub(1);
    // Depth-first, best child first (Algorithm 3); a stack of (level, candidate).
    let mut stack: Vec<(usize, Candidate)> = roots.into_iter().rev().map(|c| (top, c)).collect();
    while let Some((level, c)) = stack.pop() {
        if c.score <= best_score {
            continue;
        }
        if level == 0 {
            best_score = c.score;
            best = Some(c);
            continue;
        }
        let half = 1i64 << (level - 1);
        let mut children = Vec::with_capacity(4);
        for (dx, dy) in [(0, 0), (half, 0), (0, half), (half, half)] {
            let (ox, oy) = (c.ox + dx, c.oy + dy);
            if ox > n_lin || oy > n_lin {
                continue;
            }
            let mut child = Candidate { angle: c.angle, ox, oy, score: 0 };
            child.score = score_at(level - 1, &child);
            if child.score > best_score {
                children.push(child);
            }
        }
        children.sort_unstable_by_key(|c| c.score);
        stack.extend(children.into_iter().map(|ch| (level - 1, ch)));
    }
    best.map(|c| Found {
        pose: Pose2::new(guess.x + c.ox as f64 * res, guess.y + c.oy as f64 * res, guess.theta + (c.angle as i64 - n_angles) as f64 * step),
        score: c.score as f64 / (255.0 * points.len() as f64),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slam::field::Field;

    #[test]
    fn finds_a_pose_far_outside_refinement_reach() {
        let mut walls = Vec::new();
        for i in 0..100 {
            let t = i as f64 * 0.05;
            walls.push([t, 0.0]);
            walls.push([0.0, t]);
            walls.push([t, 5.0 - 0.02 * t]);
            walls.push([4.0, t * 0.6]);
        }
        let mut field = Field::new(0.05, 0.05);
        field.insert(&walls);
        let pyramid = Pyramid::new(&field, 6);
        let truth = Pose2::new(1.5, 2.0, 0.3);
        let inv = truth.inverse();
        let scan: Vec<[f64; 2]> = walls.iter().step_by(2).map(|p| { let (x, y) = inv.transform_point(p[0], p[1]); [x, y] }).collect();
        let guess = Pose2::new(2.3, 1.4, 0.1);
        let found = search(&pyramid, &scan, guess, Window { linear: 1.2, angular: 0.35 }, 0.5).unwrap();
        assert!(found.pose.distance_to(&truth) < 0.08 && (found.pose.theta - truth.theta).abs() < 0.02, "{found:?}");
        assert!(found.score > 0.8);
        assert!(search(&pyramid, &scan, guess, Window { linear: 0.2, angular: 0.05 }, 0.8).is_none());
    }
}
