//! Summaries of a list of errors (`docs/scoring.md`, "Statistics").

use serde::{Deserialize, Serialize};

/// Count, median, 95th percentile, maximum and mean of a list of values.
///
/// The median of an even count is the mean of the two middle values; the
/// 95th percentile is the nearest-rank one, the `ceil(0.95 n)`-th smallest
/// value (for fewer than 20 values, the largest but rounding).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    pub count: usize,
    pub median: f64,
    pub p95: f64,
    pub max: f64,
    pub mean: f64,
}

impl Stats {
    /// `None` for an empty list; NaNs are left out.
    pub fn of(values: &[f64]) -> Option<Stats> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) };
        let rank = ((0.95 * n as f64).ceil() as usize).clamp(1, n);
        Some(Stats { count: n, median, p95: v[rank - 1], max: v[n - 1], mean: v.iter().sum::<f64>() / n as f64 })
    }

    /// Root mean square of `values` (NaNs left out); `None` when empty.
    pub fn rms(values: &[f64]) -> Option<f64> {
        let v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
        (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_p95_max_by_hand() {
        // Odd count: the middle value; p95 of 5 values is the 5th (ceil 4.75).
        let s = Stats::of(&[0.3, 0.1, 0.5, 0.2, 0.4]).unwrap();
        assert_eq!((s.count, s.median, s.p95, s.max), (5, 0.3, 0.5, 0.5));
        assert!((s.mean - 0.3).abs() < 1e-15);
        // Even count: the mean of the two middle values.
        let s = Stats::of(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!(s.median, 2.5);
        // 40 values 1..=40: p95 is the 38th smallest.
        let v: Vec<f64> = (1..=40).map(f64::from).collect();
        assert_eq!(Stats::of(&v).unwrap().p95, 38.0);
        assert!(Stats::of(&[]).is_none());
        assert!(Stats::of(&[f64::NAN]).is_none());
        assert_eq!(Stats::rms(&[3.0, -4.0]).unwrap(), (12.5f64).sqrt());
    }
}
