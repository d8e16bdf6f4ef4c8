//! Median filter over neighbouring beams, thesis §6 step 4 (window 5): suppresses single-beam
//! noise while keeping depth edges, which a mean would smear.

/// Each valid range replaced by the median of the valid ranges in the `window` beams centred on
/// it; invalid ranges (`is_valid` false: error codes, out of range) are neither changed nor used,
/// so a dropout next to a wall cannot pull the wall in. An even window is treated as the next odd.
pub fn median_filter(ranges: &[f64], window: usize, is_valid: impl Fn(f64) -> bool) -> Vec<f64> {
    let half = window / 2;
    let mut out = ranges.to_vec();
    let mut buf: Vec<f64> = Vec::with_capacity(2 * half + 1);
    for (i, slot) in out.iter_mut().enumerate() {
        if !is_valid(ranges[i]) {
            continue;
        }
        buf.clear();
        let lo = i.saturating_sub(half);
        let hi = (i + half + 1).min(ranges.len());
        buf.extend(ranges[lo..hi].iter().copied().filter(|&r| is_valid(r)));
        buf.sort_unstable_by(f64::total_cmp);
        // With an even count (a neighbour invalid) the lower middle keeps a measured value.
        *slot = buf[(buf.len() - 1) / 2];
    }
    out
}
