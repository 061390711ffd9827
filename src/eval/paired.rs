//! Paired tests for the nightly gate. Both runs see the same scenes bit for
//! bit, so each scene is a paired observation:
//! - a rate over frames (success@1, coverage: one 0/1 outcome per frame) is
//!   tested by the exact one-sided McNemar test on the discordant frames;
//! - a rate over hypotheses (precision per stage, success@5, success over
//!   all), whose candidate sets differ between detector versions, by a
//!   one-sided paired permutation test over scenes: each scene's (k, n) of
//!   the two runs is swapped at random, the statistic is the difference of
//!   the pooled rates, and p = (1 + #{permuted <= observed}) / (1 + P).
//!
//! The minimum detectable drop (MDD) of each test at 80 % power is found by
//! simulation on the baseline's own per-scene counts, under the regression
//! the gate is for: each success of the baseline turns into a failure with
//! probability q (drop = q times the rate), the same for the paired and the
//! unpaired test, so the two MDDs compare like with like.

use super::metrics::drop_p_value;
use crate::geometry::{splitmix64, uniform};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

/// Per-scene successes and trials of one rate: `[k, n]`, in scene order.
pub type Counts = [[u64; 2]];

/// ln C(n, k).
fn ln_choose(n: u64, k: u64) -> f64 {
    ln_factorial(n) - ln_factorial(k) - ln_factorial(n - k)
}

fn ln_factorial(n: u64) -> f64 {
    (2..=n).map(|i| (i as f64).ln()).sum()
}

/// Exact one-sided McNemar p-value that `against` discordant pairs (the
/// baseline succeeded, now fails) out of `against + towards` arise by
/// chance: P(X >= against), X ~ Binomial(against + towards, 1/2).
pub fn mcnemar_p(against: u64, towards: u64) -> f64 {
    let n = against + towards;
    if n == 0 {
        return 1.0;
    }
    let half_n = (n as f64) * std::f64::consts::LN_2;
    (against..=n)
        .map(|k| (ln_choose(n, k) - half_n).exp())
        .sum::<f64>()
        .min(1.0)
}

/// The discordant frames of two runs of a frame rate (every n is 1):
/// (baseline 1 and now 0, baseline 0 and now 1).
pub fn discordant(base: &Counts, now: &Counts) -> (u64, u64) {
    base.iter().zip(now).fold((0, 0), |(a, t), (b, n)| {
        (a + u64::from(b[0] > n[0]), t + u64::from(b[0] < n[0]))
    })
}

/// A rate is over frames when every scene holds exactly one trial of it.
pub fn is_frame_rate(counts: &Counts) -> bool {
    counts.iter().all(|c| c[1] == 1)
}

/// Successes and trials over all scenes.
pub fn totals(counts: &Counts) -> (u64, u64) {
    counts.iter().fold((0, 0), |(k, n), c| (k + c[0], n + c[1]))
}

fn pooled(counts: &Counts) -> f64 {
    let (k, n) = totals(counts);
    if n == 0 { 0.0 } else { k as f64 / n as f64 }
}

/// One-sided paired permutation p-value that `now`'s pooled rate is below
/// `base`'s by chance: `permutations` random swaps of the two runs' counts
/// scene by scene, from `seed`. 1 for identical runs.
pub fn permutation_p(base: &Counts, now: &Counts, permutations: usize, seed: u64) -> f64 {
    let observed = pooled(now) - pooled(base);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut a, mut b) = (base.to_vec(), now.to_vec());
    let mut as_low = 0usize;
    for _ in 0..permutations {
        for (i, (x, y)) in base.iter().zip(now).enumerate() {
            let swap = uniform(&mut rng) < 0.5;
            (a[i], b[i]) = if swap { (*y, *x) } else { (*x, *y) };
        }
        // A tolerance keeps ties (identical runs) counted as ties.
        if pooled(&b) - pooled(&a) <= observed + 1e-12 {
            as_low += 1;
        }
    }
    (1 + as_low) as f64 / (1 + permutations) as f64
}

/// Which test a gated rate gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Test {
    /// Exact McNemar over frames.
    Mcnemar,
    /// Paired permutation over scenes.
    Permutation,
    /// Two-proportion z test (no per-scene counts to pair).
    Unpaired,
}

/// Permutations of the gate's own test.
pub const PERMUTATIONS: usize = 9999;
/// Simulated regressions per drop in the power search, and the permutations
/// of each (fewer: only whether p < 0.01 matters).
const POWER_RUNS: usize = 100;
const POWER_PERMUTATIONS: usize = 499;

/// The one-sided paired p-value of the drop from `base` to `now`.
pub fn paired_p(base: &Counts, now: &Counts, seed: u64) -> (Test, f64) {
    if is_frame_rate(base) && is_frame_rate(now) {
        let (against, towards) = discordant(base, now);
        (Test::Mcnemar, mcnemar_p(against, towards))
    } else {
        (
            Test::Permutation,
            permutation_p(base, now, PERMUTATIONS, seed),
        )
    }
}

/// The baseline after a simulated regression: each success turns into a
/// failure with probability `q`.
fn regress(base: &Counts, q: f64, rng: &mut ChaCha8Rng) -> Vec<[u64; 2]> {
    base.iter()
        .map(|&[k, n]| [(0..k).filter(|_| uniform(rng) >= q).count() as u64, n])
        .collect()
}

/// The smallest drop (rate) `test` flags with 80 % power on these baseline
/// counts. A drop flags when it exceeds `min_drop` and the test gives
/// p < `max_p`. None when not even losing every success would be flagged.
pub fn minimum_detectable_drop(
    base: &Counts,
    test: Test,
    min_drop: f64,
    max_p: f64,
    seed: u64,
) -> Option<f64> {
    let rate = pooled(base);
    let (k, n) = totals(base);
    let power = |q: f64| {
        let mut rng = ChaCha8Rng::seed_from_u64(splitmix64(seed ^ q.to_bits()));
        let flagged = (0..POWER_RUNS)
            .filter(|r| {
                let now = regress(base, q, &mut rng);
                let drop = rate - pooled(&now);
                let p = match test {
                    Test::Unpaired => drop_p_value((k, n), (totals(&now).0, n)),
                    Test::Mcnemar => {
                        let (a, t) = discordant(base, &now);
                        mcnemar_p(a, t)
                    }
                    Test::Permutation => {
                        permutation_p(base, &now, POWER_PERMUTATIONS, splitmix64(seed ^ *r as u64))
                    }
                };
                drop > min_drop && p < max_p
            })
            .count();
        flagged as f64 / POWER_RUNS as f64
    };
    if rate == 0.0 || power(1.0) < 0.8 {
        return None;
    }
    // Power grows with q: bisect to 1/256 of the rate.
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..8 {
        let mid = (lo + hi) / 2.0;
        if power(mid) >= 0.8 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi * rate)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mcnemar_matches_hand_worked_examples() {
        // 10 discordant frames, 9 against: (C(10,9) + C(10,10)) / 2^10.
        assert!((mcnemar_p(9, 1) - 11.0 / 1024.0).abs() < 1e-12);
        // All 7 against: 1/128.
        assert!((mcnemar_p(7, 0) - 1.0 / 128.0).abs() < 1e-12);
        // Evenly split 5 / 5: P(X >= 5) = (252/2 + 386) / 1024 = 638 / 1024.
        assert!((mcnemar_p(5, 5) - 638.0 / 1024.0).abs() < 1e-12);
        assert_eq!(mcnemar_p(0, 0), 1.0);
    }

    #[test]
    fn permutation_is_seeded_and_one_for_identical_runs() {
        let base = [[3, 4], [1, 5], [2, 2], [0, 3], [4, 6]];
        assert_eq!(permutation_p(&base, &base, 999, 7), 1.0);
        let now = [[1, 4], [0, 5], [1, 2], [0, 3], [2, 6]];
        let p = permutation_p(&base, &now, 999, 7);
        assert_eq!(p, permutation_p(&base, &now, 999, 7));
        // Every scene drops: only the all-unswapped assignment (1 in 32) is
        // as low as the observed, so p is near 1/32.
        assert!(p < 0.1, "p = {p}");
    }

    #[test]
    fn pairing_detects_smaller_drops_than_the_unpaired_test() {
        // 200 frames at 90 %: McNemar needs about 9.5 expected flips for
        // 80 % power, the unpaired test about twice as many.
        let base: Vec<[u64; 2]> = (0..200).map(|i| [u64::from(i % 10 != 0), 1]).collect();
        let paired = minimum_detectable_drop(&base, Test::Mcnemar, 0.02, 0.01, 1).unwrap();
        let unpaired = minimum_detectable_drop(&base, Test::Unpaired, 0.02, 0.01, 1).unwrap();
        assert!(paired < 0.07 && paired > 0.03, "paired MDD {paired}");
        assert!(
            unpaired > 1.5 * paired,
            "unpaired {unpaired} vs paired {paired}"
        );
    }
}
