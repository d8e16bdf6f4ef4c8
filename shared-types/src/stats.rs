//! Order statistics of measured samples, one definition for every report and benchmark (the
//! run summary, `robot trace report`, the `bench` commands).
//!
//! Percentiles are **nearest-rank**: the value at rank ⌈q·N⌉ of the N sorted values (rank
//! clamped to 1…N), so every figure is a value that was measured, never an interpolation.
//! The median is the 0.5 percentile: the lower middle value when N is even.
//!
//! NaN samples are left out: a NaN is no measurement, and sorting it with the numbers would put
//! it at either end depending on its sign bit. So the figures are of the numbers only; callers
//! that must report doubtful samples count them themselves.

/// The 1-based nearest rank ⌈q·n⌉, clamped to 1…n. `None` when `n` is 0 or `q` is not in 0…1.
/// A product within 1e-9 of an integer counts as that integer (0.999 · 1000 is rank 999, not
/// 1000 through rounding).
pub fn nearest_rank(n: usize, q: f64) -> Option<usize> {
    if n == 0 || !(0.0..=1.0).contains(&q) {
        return None;
    }
    let exact = q * n as f64;
    let rank = if (exact - exact.round()).abs() < 1e-9 { exact.round() } else { exact.ceil() };
    Some((rank as usize).clamp(1, n))
}

/// Nearest-rank percentile `q` (0…1) of values already sorted ascending; `None` when empty or
/// `q` is out of range.
pub fn percentile_of_sorted<T: Copy>(sorted: &[T], q: f64) -> Option<T> {
    nearest_rank(sorted.len(), q).map(|rank| sorted[rank - 1])
}

/// The samples without NaN, sorted ascending (for several percentiles of one set).
pub fn sorted(samples: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = samples.iter().copied().filter(|v| !v.is_nan()).collect();
    out.sort_unstable_by(f64::total_cmp);
    out
}

/// Nearest-rank percentile `q` (0…1) of `samples` (any order, NaN left out); `None` when no
/// number is left or `q` is out of range.
pub fn percentile(samples: &[f64], q: f64) -> Option<f64> {
    percentile_of_sorted(&sorted(samples), q)
}

/// The median (nearest rank, the lower middle for an even count).
pub fn median(samples: &[f64]) -> Option<f64> {
    percentile(samples, 0.5)
}

/// The arithmetic mean of the numbers (NaN left out); `None` when there are none.
pub fn mean(samples: &[f64]) -> Option<f64> {
    let (sum, n) = samples.iter().filter(|v| !v.is_nan()).fold((0.0, 0usize), |(s, n), &v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_of_one_to_hundred() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.5), Some(50.0));
        assert_eq!(percentile(&v, 0.99), Some(99.0));
        assert_eq!(percentile(&v, 1.0), Some(100.0));
        assert_eq!(percentile(&v, 0.0), Some(1.0), "rank clamped to 1");
        assert_eq!(percentile(&[3.0], 0.01), Some(3.0));
    }

    #[test]
    fn ranks_are_exact_where_the_product_is_an_integer() {
        assert_eq!(nearest_rank(1000, 0.999), Some(999));
        assert_eq!(nearest_rank(1000, 0.99), Some(990));
        assert_eq!(nearest_rank(100, 0.99), Some(99));
        assert_eq!(nearest_rank(10, 0.55), Some(6));
        assert_eq!(nearest_rank(3, 0.5), Some(2));
        assert_eq!(nearest_rank(4, 0.5), Some(2), "the lower middle");
    }

    #[test]
    fn empty_input_and_bad_quantiles_give_none() {
        assert_eq!(percentile(&[], 0.5), None);
        assert_eq!(median(&[]), None);
        assert_eq!(mean(&[]), None);
        assert_eq!(percentile_of_sorted::<i64>(&[], 0.5), None);
        assert_eq!(percentile(&[1.0], 1.5), None);
        assert_eq!(percentile(&[1.0], -0.1), None);
        assert_eq!(percentile(&[1.0], f64::NAN), None);
    }

    #[test]
    fn nan_samples_are_left_out() {
        let v = [f64::NAN, 3.0, -f64::NAN, 1.0, 2.0];
        assert_eq!(sorted(&v), vec![1.0, 2.0, 3.0]);
        assert_eq!(median(&v), Some(2.0));
        assert_eq!(percentile(&v, 1.0), Some(3.0));
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(mean(&v), Some(2.0));
        assert_eq!(median(&[f64::NAN, f64::NAN]), None);
        assert_eq!(mean(&[f64::NAN]), None);
    }

    #[test]
    fn integers_through_the_sorted_form() {
        let mut ns = vec![30_i64, 10, 20];
        ns.sort_unstable();
        assert_eq!(percentile_of_sorted(&ns, 0.5), Some(20));
        assert_eq!(percentile_of_sorted(&ns, 0.99), Some(30));
    }

    #[test]
    fn order_of_the_input_does_not_matter() {
        assert_eq!(median(&[5.0, -1.0, 3.0, 4.0, 0.5]), Some(3.0));
        assert_eq!(percentile(&[0.25, -0.0, 0.0, -3.5], 0.25), Some(-3.5));
    }
}
