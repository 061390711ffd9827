//! Rates with honest uncertainty: Wilson score intervals, and the one-sided
//! two-proportion test the nightly gate uses to call a drop significant.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

/// A proportion k / n with its 95 % Wilson score interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    pub rate: f64,
    pub lo: f64,
    pub hi: f64,
    pub n: u64,
}

impl std::fmt::Display for Rate {
    /// `72.3 % [65.1, 78.6] (n = 120)`: percent, then the Wilson interval;
    /// `- (n = 0)` where nothing was measured.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.n == 0 {
            return write!(f, "- (n = 0)");
        }
        write!(
            f,
            "{:.1} % [{:.1}, {:.1}] (n = {})",
            100.0 * self.rate,
            100.0 * self.lo,
            100.0 * self.hi,
            self.n
        )
    }
}

impl Rate {
    /// The count of successes behind the rate (k of n).
    pub fn successes(&self) -> u64 {
        (self.rate * self.n as f64).round() as u64
    }

    /// Whether the rate is one a run can produce: finite, within [0, 1] and its interval, n > 0.
    pub fn check(&self) -> Result<(), String> {
        let finite = [self.rate, self.lo, self.hi].iter().all(|v| v.is_finite());
        if !finite
            || !(0.0..=1.0).contains(&self.rate)
            || self.lo > self.rate
            || self.hi < self.rate
        {
            return Err(format!(
                "rate {} with interval [{}, {}] is not a proportion",
                self.rate, self.lo, self.hi
            ));
        }
        if self.n == 0 {
            return Err("n = 0: nothing was measured".into());
        }
        Ok(())
    }
}

/// The two-sided 95 % normal quantile.
const Z95: f64 = 1.959_963_984_540_054;

/// k successes of n with the Wilson score interval (Wilson 1927); with n = 0
/// the rate is 0 and the interval all of [0, 1].
pub fn wilson(k: u64, n: u64) -> Rate {
    if n == 0 {
        return Rate {
            rate: 0.0,
            lo: 0.0,
            hi: 1.0,
            n,
        };
    }
    let (nf, p) = (n as f64, k as f64 / n as f64);
    let z2 = Z95 * Z95;
    let centre = (p + z2 / (2.0 * nf)) / (1.0 + z2 / nf);
    let half = Z95 * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt() / (1.0 + z2 / nf);
    // The interval reaches 0 or 1 exactly when k does; say so exactly.
    let lo = if k == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if k == n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    Rate { rate: p, lo, hi, n }
}

/// One-sided p-value that `now` is below `baseline` (pooled two-proportion z test);
/// 1 when there is no data or no variance to test.
pub fn drop_p_value(baseline: (u64, u64), now: (u64, u64)) -> f64 {
    let ((kb, nb), (kn, nn)) = (baseline, now);
    if nb == 0 || nn == 0 {
        return 1.0;
    }
    let (pb, pn) = (kb as f64 / nb as f64, kn as f64 / nn as f64);
    let pooled = (kb + kn) as f64 / (nb + nn) as f64;
    let se = (pooled * (1.0 - pooled) * (1.0 / nb as f64 + 1.0 / nn as f64)).sqrt();
    if se == 0.0 {
        return if pn < pb { 0.0 } else { 1.0 };
    }
    let z = (pb - pn) / se;
    1.0 - Normal::standard().cdf(z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_published_intervals() {
        // 8 of 10: 0.490-0.943 (Newcombe 1998, method 3).
        let r = wilson(8, 10);
        assert!(
            (r.lo - 0.490).abs() < 5e-4 && (r.hi - 0.943).abs() < 5e-4,
            "{r:?}"
        );
        // 0 of 10: 0-0.278; 10 of 10: 0.722-1.
        let (zero, all) = (wilson(0, 10), wilson(10, 10));
        assert!(
            zero.lo == 0.0 && (zero.hi - 0.2775).abs() < 5e-4,
            "{zero:?}"
        );
        assert!((all.lo - 0.7225).abs() < 5e-4 && all.hi == 1.0, "{all:?}");
        assert_eq!(
            wilson(0, 0),
            Rate {
                rate: 0.0,
                lo: 0.0,
                hi: 1.0,
                n: 0
            }
        );
    }

    #[test]
    fn two_proportion_test_matches_the_textbook() {
        // 80/100 before, 60/100 now: z = 0.2 / sqrt(0.7 * 0.3 * 0.02) = 3.086, p = 0.00101.
        let p = drop_p_value((80, 100), (60, 100));
        assert!((p - 0.001014).abs() < 2e-5, "p = {p}");
        // A rise is no drop; three samples cannot show one.
        assert!(drop_p_value((60, 100), (80, 100)) > 0.99);
        let small = drop_p_value((3, 3), (2, 3)); // z = 1.095
        assert!((small - 0.1367).abs() < 1e-3 && small > 0.01, "p = {small}");
        assert_eq!(drop_p_value((0, 0), (1, 2)), 1.0);
    }
}
