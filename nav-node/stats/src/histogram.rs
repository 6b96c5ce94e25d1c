//! A fixed-size latency histogram: no allocation after it is made, constant time per record.

/// Log-linear histogram of latencies in µs: 1 µs resolution below 64 µs, then 64 buckets per
/// power of two (≈ 1.1 % relative), up to about 70 s.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    buckets: Box<[u64; Self::BUCKETS]>,
    count: u64,
    max: u32,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self {
            buckets: Box::new([0; Self::BUCKETS]),
            count: 0,
            max: 0,
        }
    }
}

impl LatencyHistogram {
    const SUB: u32 = 64;
    const BUCKETS: usize = (Self::SUB * 21) as usize;

    fn index(us: u32) -> usize {
        if us < Self::SUB {
            return us as usize;
        }
        let exp = 31 - us.leading_zeros(); // ≥ 6
        let shift = exp - 6;
        let idx = (exp - 5) * Self::SUB + ((us >> shift) - Self::SUB);
        (idx as usize).min(Self::BUCKETS - 1)
    }

    fn lower_bound(idx: usize) -> u32 {
        let idx = idx as u32;
        if idx < Self::SUB {
            return idx;
        }
        let exp = idx / Self::SUB + 5;
        let shift = exp - 6;
        (Self::SUB + idx % Self::SUB) << shift
    }

    /// Records one latency.
    pub fn record(&mut self, us: u32) {
        self.buckets[Self::index(us)] += 1;
        self.count += 1;
        self.max = self.max.max(us);
    }

    /// Number of records.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Largest record, µs.
    pub fn max(&self) -> u32 {
        self.max
    }

    /// The q-quantile (0–1), µs, to the histogram's resolution (the bucket's lower bound).
    pub fn quantile(&self, q: f64) -> u32 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((q * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (i, n) in self.buckets.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return Self::lower_bound(i).min(self.max);
            }
        }
        self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_quantiles_are_within_its_resolution() {
        let mut h = LatencyHistogram::default();
        for us in 1..=10_000u32 {
            h.record(us);
        }
        let p50 = h.quantile(0.5) as f64;
        let p99 = h.quantile(0.99) as f64;
        assert!((p50 - 5000.0).abs() / 5000.0 < 0.02, "{p50}");
        assert!((p99 - 9900.0).abs() / 9900.0 < 0.02, "{p99}");
        assert_eq!(h.max(), 10_000);
        assert!((9800..=10_000).contains(&h.quantile(1.0)));
        let mut small = LatencyHistogram::default();
        small.record(7);
        assert_eq!((small.quantile(0.5), small.quantile(0.99)), (7, 7));
        assert_eq!(LatencyHistogram::default().quantile(0.5), 0);
        for us in [0u32, 1, 63, 64, 65, 127, 128, 1_000_000, u32::MAX] {
            let i = LatencyHistogram::index(us);
            assert!(LatencyHistogram::lower_bound(i) <= us, "{us}");
        }
    }
}
