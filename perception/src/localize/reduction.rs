//! Reduction filter, thesis §6 step 4: walk the scan, average consecutive points while they stay
//! within radius r of the run's first point, emit the mean. Gives roughly even spacing (~r), so
//! near walls with dense beams do not outweigh far ones in ICP, and fewer points to match.

/// The reduced points, in order. `radius` ≤ 0 returns the points unchanged.
pub fn reduction_filter(points: &[[f64; 2]], radius: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(points.len());
    let Some(&first) = points.first() else { return out };
    let r2 = radius * radius;
    let (mut anchor, mut sum, mut count) = (first, first, 1.0);
    for &p in &points[1..] {
        let (dx, dy) = (p[0] - anchor[0], p[1] - anchor[1]);
        if dx * dx + dy * dy <= r2 {
            sum[0] += p[0];
            sum[1] += p[1];
            count += 1.0;
        } else {
            out.push([sum[0] / count, sum[1] / count]);
            (anchor, sum, count) = (p, p, 1.0);
        }
    }
    out.push([sum[0] / count, sum[1] / count]);
    out
}
