//! # nav-stats: the one statistics module of the project
//!
//! Used by the node's telemetry ([`LatencyHistogram`]: fixed size, no allocation after start),
//! `nav-node bench` and the HIL scoring and reports ([`Summary`], [`percentile_sorted`],
//! [`bin_counts`]). Percentiles are nearest-rank throughout: the value of the ⌈q·n⌉-th smallest
//! sample, so every percentile reported is a value that was measured.
#![warn(missing_docs)]

mod histogram;

pub use histogram::LatencyHistogram;

/// Nearest-rank percentile `q` (0–1) of `sorted` (ascending); NaN when empty.
pub fn percentile_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = (q * sorted.len() as f64).ceil().max(1.0) as usize;
    sorted[rank.min(sorted.len()) - 1]
}

/// p50, p99, p99.9 and the maximum of a sample, in the sample's unit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Number of samples.
    pub count: usize,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
}

impl Summary {
    /// The summary of `samples` (sorted in place); `None` when empty.
    pub fn of(samples: &mut [f64]) -> Option<Self> {
        if samples.is_empty() {
            return None;
        }
        samples.sort_by(f64::total_cmp);
        Some(Self {
            count: samples.len(),
            p50: percentile_sorted(samples, 0.5),
            p99: percentile_sorted(samples, 0.99),
            p999: percentile_sorted(samples, 0.999),
            max: samples[samples.len() - 1],
        })
    }

    /// The summary of integer samples (µs latencies); `None` when empty.
    pub fn of_u32(samples: &[u32]) -> Option<Self> {
        let mut v: Vec<f64> = samples.iter().map(|&x| f64::from(x)).collect();
        Self::of(&mut v)
    }
}

/// Counts of `values` in `bins` equal bins spanning `lo..hi` (values outside are put in the
/// first or last bin; NaN is left out), for histogram plots.
pub fn bin_counts(
    values: impl IntoIterator<Item = f64>,
    lo: f64,
    hi: f64,
    bins: usize,
) -> Vec<u64> {
    let mut counts = vec![0u64; bins.max(1)];
    let width = (hi - lo) / counts.len() as f64;
    let last = counts.len() - 1;
    for v in values.into_iter().filter(|v| !v.is_nan()) {
        let b = if width > 0.0 {
            ((v - lo) / width).floor()
        } else {
            0.0
        };
        counts[(b.max(0.0) as usize).min(last)] += 1;
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn nearest_rank_percentiles_are_measured_values() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        let s = Summary::of(&mut v).unwrap();
        assert_eq!(
            (s.count, s.p50, s.p99, s.p999, s.max),
            (100, 50.0, 99.0, 100.0, 100.0)
        );
        assert_eq!(Summary::of(&mut [7.0]).unwrap().p99, 7.0);
        assert!(Summary::of(&mut []).is_none());
        assert!(percentile_sorted(&[], 0.5).is_nan());
        let s = Summary::of_u32(&(1..=1000).collect::<Vec<u32>>()).unwrap();
        assert_eq!((s.p50, s.p99, s.p999, s.max), (500.0, 990.0, 999.0, 1000.0));
    }

    #[test]
    fn bins_count_every_value_once() {
        assert_eq!(
            bin_counts(
                [0.0, 0.5, 1.0, 9.99, 10.0, -3.0, 42.0, f64::NAN],
                0.0,
                10.0,
                5
            ),
            [4, 0, 0, 0, 3]
        );
        assert_eq!(bin_counts([3.0, 3.0], 3.0, 3.0, 4), [2, 0, 0, 0]);
    }

    proptest! {
        #[test]
        fn percentiles_are_ordered_and_bins_sum_to_the_count(
            mut v in proptest::collection::vec(-1e6..1e6f64, 1..300),
            bins in 1usize..50,
        ) {
            let s = Summary::of(&mut v).unwrap();
            prop_assert!(v[0] <= s.p50 && s.p50 <= s.p99 && s.p99 <= s.p999 && s.p999 <= s.max);
            prop_assert!(v.contains(&s.p99));
            let c = bin_counts(v.iter().copied(), v[0], s.max, bins);
            prop_assert_eq!(c.iter().sum::<u64>() as usize, v.len());
        }
    }
}
