//! Statistics behind Table 3, the aggregate figures and the regression check: location and
//! spread of a sample, percentile bootstrap intervals, and the one definition of the
//! episode at which a learning run has converged (docs/model.md §5).
//!
//! Conventions: an empty sample has no mean, median or quantile, so those return NaN
//! (which prints as `NaN` in a table instead of a made-up number); a sample containing NaN
//! gives NaN as well, so a broken value is never silently sorted away.

use crate::error::{Error, Result};
use crate::seeding::{self, Stream};
use crate::store::record::EpisodeRecord;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// Bootstrap resamples behind every interval of Table 3, of the robustness table and of the
/// aggregate figures' bands.
pub const TABLE_RESAMPLES: usize = 2000;

/// Confidence of every such interval.
pub const TABLE_CONFIDENCE: f64 = 0.95;

/// The generator of bootstrap stream `purpose` ([`Stream::Bootstrap`] of run seed 0). Each
/// table cell and figure has its own `purpose`, so adding one never shifts the others.
pub fn bootstrap_rng(purpose: u64) -> seeding::Rng {
    seeding::rng(0, Stream::Bootstrap, purpose)
}

/// Arithmetic mean; NaN for an empty sample.
pub fn mean(sample: &[f64]) -> f64 {
    if sample.is_empty() {
        return f64::NAN;
    }
    sample.iter().sum::<f64>() / sample.len() as f64
}

/// The 0.5 quantile (see [`quantile`]): the middle value, or the mean of the two middle
/// values for an even-sized sample; NaN for an empty sample.
pub fn median(sample: &[f64]) -> f64 {
    quantile(sample, 0.5)
}

/// The `q` quantile of `sample`, `q` in [0, 1], by linear interpolation between order
/// statistics (Hyndman & Fan type 7, the default of R and NumPy): with the sample sorted
/// as x₀ ≤ … ≤ x_{n−1} and h = (n − 1)·q, the result is x_⌊h⌋ + (h − ⌊h⌋)·(x_⌊h⌋₊₁ − x_⌊h⌋).
/// So q = 0 is the minimum and q = 1 the maximum.
///
/// NaN if the sample is empty, contains NaN, or `q` is outside [0, 1].
pub fn quantile(sample: &[f64], q: f64) -> f64 {
    if sample.is_empty() || !(0.0..=1.0).contains(&q) || sample.iter().any(|x| x.is_nan()) {
        return f64::NAN;
    }
    let mut sorted = sample.to_vec();
    sorted.sort_by(f64::total_cmp);
    quantile_sorted(&sorted, q)
}

/// [`quantile`] of a sample already sorted ascending and free of NaN, `q` in [0, 1].
fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    let frac = h - lo as f64;
    if frac == 0.0 {
        // Avoids 0·∞ = NaN when the neighbour is infinite.
        return sorted[lo];
    }
    sorted[lo] + frac * (sorted[hi] - sorted[lo])
}

/// Interquartile range, the 0.75 quantile minus the 0.25 quantile (both as in
/// [`quantile`]); NaN for an empty sample.
pub fn iqr(sample: &[f64]) -> f64 {
    quantile(sample, 0.75) - quantile(sample, 0.25)
}

/// Percentile bootstrap confidence interval of `statistic` over `sample`.
///
/// Draws `resamples` samples of the same size with replacement (indices from `rng`, so the
/// interval is reproducible from the stream it is given), evaluates `statistic` on each,
/// and returns the (1 − c)/2 and (1 + c)/2 quantiles of those values (as in [`quantile`]),
/// c = `confidence`. Resamples whose statistic is NaN are left out.
///
/// A constant sample gives the exact interval `(s, s)`, s = `statistic(sample)`, without
/// drawing anything: every resample equals the sample, and this way rounding in the
/// statistic cannot widen the interval.
///
/// `None` when no interval can be formed: an empty sample, zero resamples, a confidence
/// outside the open interval (0, 1), or a statistic that is NaN on every resample.
pub fn bootstrap_ci<R: Rng + ?Sized>(
    sample: &[f64],
    statistic: impl Fn(&[f64]) -> f64,
    resamples: usize,
    confidence: f64,
    rng: &mut R,
) -> Option<(f64, f64)> {
    if sample.is_empty() || resamples == 0 || !(confidence > 0.0 && confidence < 1.0) {
        return None;
    }
    if sample.iter().all(|&x| x == sample[0]) {
        let s = statistic(sample);
        return if s.is_nan() { None } else { Some((s, s)) };
    }
    let n = sample.len();
    let mut resample = vec![0.0; n];
    let mut values = Vec::with_capacity(resamples);
    for _ in 0..resamples {
        for slot in resample.iter_mut() {
            *slot = sample[rng.random_range(0..n)];
        }
        let s = statistic(&resample);
        if !s.is_nan() {
            values.push(s);
        }
    }
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let tail = (1.0 - confidence) / 2.0;
    Some((quantile_sorted(&values, tail), quantile_sorted(&values, 1.0 - tail)))
}

/// Mean across seeds, per episode index, with a percentile bootstrap interval of that
/// mean: element i is `(mean, lo, hi)` over `series[s][i]` for every seed s whose run has
/// an episode i. Runs of unequal length are allowed; the output is as long as the longest
/// run, and late indices then average over the runs that reached them.
///
/// One seed gives the exact band (v, v, v). `lo` and `hi` are NaN when no interval can be
/// formed for the parameters given (zero `resamples`, `confidence` outside (0, 1); see
/// [`bootstrap_ci`]). Empty input gives an empty vector.
pub fn bootstrap_mean_band<R: Rng + ?Sized>(
    series: &[Vec<f64>],
    resamples: usize,
    confidence: f64,
    rng: &mut R,
) -> Vec<(f64, f64, f64)> {
    let len = series.iter().map(Vec::len).max().unwrap_or(0);
    let mut column = Vec::with_capacity(series.len());
    (0..len)
        .map(|i| {
            column.clear();
            column.extend(series.iter().filter_map(|run| run.get(i).copied()));
            let m = mean(&column);
            let (lo, hi) = bootstrap_ci(&column, mean, resamples, confidence, rng)
                .unwrap_or((f64::NAN, f64::NAN));
            (m, lo, hi)
        })
        .collect()
}

/// The definition of "episodes to converge" used in Table 3 (docs/model.md §5), with its three
/// numbers as parameters. Read from the `[convergence]` section of a config when present.
///
/// Episode k (1-based) is the converged episode when it is the first k for which
/// 1. every `window`-episode moving average of adjustment steps over a window starting at
///    an episode j ≥ k (windows [j, j + window − 1] lying wholly inside the run) is within
///    ±`tolerance_steps` (inclusive) of the average of the last `window` episodes, and
/// 2. at least `success_fraction` of the episodes k … n succeeded.
///
/// Consequences, deliberately kept because they follow from the words of the definition:
/// - a run shorter than `window` episodes never converges;
/// - k is at most n − window + 1, because from there on there is no window left;
/// - at k = n − window + 1 the only window is the last one, which always matches itself,
///   so criterion 1 holds trivially there: a run whose last `window` episodes succeed
///   (well enough for criterion 2) converges at the latest at n − window + 1, however much
///   its steps oscillated. A k that close to the end means "not demonstrably converged"
///   and should be read as such.
/// - criterion 2 is not monotone in k (a late failure weighs more in a shorter tail), so
///   the first k that satisfies both is taken, not the first after which both always hold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConvergenceRule {
    /// Episodes per moving-average window.
    pub window: usize,
    /// Allowed distance of each moving average from the final one, adjustment steps.
    pub tolerance_steps: f64,
    /// Fraction of episodes from k on that must succeed, in [0, 1].
    pub success_fraction: f64,
}

impl Default for ConvergenceRule {
    /// docs/model.md §5: 5-episode windows, ±1 step, 90 % success.
    fn default() -> Self {
        ConvergenceRule { window: 5, tolerance_steps: 1.0, success_fraction: 0.9 }
    }
}

/// Slack for comparing a success count with fraction × count, so that e.g. 27 of 30 passes
/// 0.9 although 0.9 · 30 rounds above 27 in binary.
const FRACTION_SLACK: f64 = 1e-9;

impl ConvergenceRule {
    /// Check the parameters; field names are given as `convergence.<field>`.
    pub fn validate(&self, file: &str) -> Result<()> {
        if self.window < 1 {
            return Err(Error::config(
                file,
                "convergence.window",
                format!("must be at least 1 episode, got {}", self.window),
            ));
        }
        if !(self.tolerance_steps.is_finite() && self.tolerance_steps >= 0.0) {
            return Err(Error::config(
                file,
                "convergence.tolerance_steps",
                format!("must be a finite number ≥ 0, got {}", self.tolerance_steps),
            ));
        }
        if !(0.0..=1.0).contains(&self.success_fraction) {
            return Err(Error::config(
                file,
                "convergence.success_fraction",
                format!("must be in [0, 1], got {}", self.success_fraction),
            ));
        }
        Ok(())
    }

    /// The one-sentence definition printed under Table 3, with this rule's numbers.
    pub fn describe(&self) -> String {
        let plural = if trim(self.tolerance_steps) == "1" { "" } else { "s" };
        format!(
            "Episodes to converge: the first episode k such that every {w}-episode moving \
             average of adjustment steps from episode k on stays within ±{t} step{plural} of \
             the average of the last {w} episodes, and at least {p} % of the episodes from k \
             on succeed.",
            w = self.window,
            t = trim(self.tolerance_steps),
            p = trim(self.success_fraction * 100.0),
        )
    }

    /// The converged episode (1-based) of a run given its adjustment steps and successes
    /// per episode, or `None` if it never converges. `None` as well when the two series
    /// differ in length, since they cannot then describe the same run.
    pub fn converged_episode(&self, steps: &[usize], success: &[bool]) -> Option<usize> {
        let n = steps.len();
        let w = self.window;
        if n != success.len() || w == 0 || n < w {
            return None;
        }
        // Compare window sums with tolerance × w: the sums are exact integers, so a moving
        // average exactly on the band edge is not lost to rounding of a division.
        let sum = |start: usize| steps[start..start + w].iter().sum::<usize>() as f64;
        let reference = sum(n - w);
        let band = self.tolerance_steps * w as f64;
        let last_start = n - w;
        // inside_from[j]: every window starting at j or later is inside the band.
        let mut inside_from = vec![false; last_start + 1];
        let mut all_inside = true;
        for j in (0..=last_start).rev() {
            all_inside &= (sum(j) - reference).abs() <= band;
            inside_from[j] = all_inside;
        }
        // successes_from[j]: successes among episodes j … n−1 (0-based).
        let mut successes_from = vec![0usize; n + 1];
        for j in (0..n).rev() {
            successes_from[j] = successes_from[j + 1] + usize::from(success[j]);
        }
        (0..=last_start)
            .find(|&j| {
                let tail = (n - j) as f64;
                inside_from[j]
                    && successes_from[j] as f64 + FRACTION_SLACK >= self.success_fraction * tail
            })
            .map(|j| j + 1)
    }

    /// [`converged_episode`](Self::converged_episode) of a run's episode records, in the
    /// order given.
    pub fn converged_episode_of(&self, records: &[EpisodeRecord]) -> Option<usize> {
        let steps: Vec<usize> = records.iter().map(|r| r.steps).collect();
        let success: Vec<bool> = records.iter().map(|r| r.success).collect();
        self.converged_episode(&steps, &success)
    }
}

/// The converged episode under the default rule (docs/model.md §5); see [`ConvergenceRule`].
pub fn converged_episode(steps: &[usize], success: &[bool]) -> Option<usize> {
    ConvergenceRule::default().converged_episode(steps, success)
}

/// A number for a sentence: no trailing zeros, at most 6 decimals.
fn trim(x: f64) -> String {
    let rounded = (x * 1e6).round() / 1e6;
    format!("{rounded}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn quantiles_of_hand_made_sample() {
        // Sorted: 1 2 4 7 10; h = 4q.
        let s = [7.0, 1.0, 10.0, 4.0, 2.0];
        assert_eq!(quantile(&s, 0.0), 1.0);
        assert_eq!(quantile(&s, 1.0), 10.0);
        assert_eq!(median(&s), 4.0);
        assert_eq!(quantile(&s, 0.25), 2.0);
        assert_eq!(quantile(&s, 0.75), 7.0);
        // h = 0.4 → 1 + 0.4·(2 − 1)
        assert!((quantile(&s, 0.1) - 1.4).abs() < 1e-12);
        // h = 3.6 → 7 + 0.6·(10 − 7)
        assert!((quantile(&s, 0.9) - 8.8).abs() < 1e-12);
        assert_eq!(iqr(&s), 5.0);
        assert_eq!(mean(&s), 4.8);
        // Even size: median is the mean of the middle two.
        assert_eq!(median(&[3.0, 1.0, 2.0, 10.0]), 2.5);
        assert_eq!(quantile(&[5.0], 0.3), 5.0);
    }

    #[test]
    fn empty_and_invalid_give_nan() {
        assert!(mean(&[]).is_nan());
        assert!(median(&[]).is_nan());
        assert!(iqr(&[]).is_nan());
        assert!(quantile(&[1.0, 2.0], 1.5).is_nan());
        assert!(quantile(&[1.0, 2.0], -0.1).is_nan());
        assert!(median(&[1.0, f64::NAN, 2.0]).is_nan());
    }

    #[test]
    fn bootstrap_covers_true_mean_of_normal() {
        let mut rng = ChaCha8Rng::seed_from_u64(20220101);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let repetitions = 200;
        let mut covered = 0;
        for _ in 0..repetitions {
            let sample: Vec<f64> = (0..30).map(|_| normal.sample(&mut rng)).collect();
            let (lo, hi) = bootstrap_ci(&sample, mean, 1000, 0.95, &mut rng).unwrap();
            assert!(lo < hi);
            if lo <= 0.0 && 0.0 <= hi {
                covered += 1;
            }
        }
        let rate = covered as f64 / repetitions as f64;
        assert!((0.88..=0.99).contains(&rate), "coverage {rate}");
    }

    #[test]
    fn bootstrap_interval_narrows_with_sample_size() {
        // Guards against an interval that ignores the data (e.g. a fixed width).
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let normal = Normal::new(5.0, 2.0).unwrap();
        let small: Vec<f64> = (0..10).map(|_| normal.sample(&mut rng)).collect();
        let large: Vec<f64> = (0..1000).map(|_| normal.sample(&mut rng)).collect();
        let (a, b) = bootstrap_ci(&small, mean, 500, 0.95, &mut rng).unwrap();
        let (c, d) = bootstrap_ci(&large, mean, 500, 0.95, &mut rng).unwrap();
        assert!(d - c < (b - a) / 3.0, "{a} {b} {c} {d}");
        assert!(c < 5.0 && 5.0 < d);
    }

    #[test]
    fn bootstrap_exact_on_constant_sample_and_none_when_impossible() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        // The mean of [0.1; 3] is 0.10000000000000002 in binary; the interval is exactly
        // that value, not widened by resamples that round differently.
        let s = [0.1; 3];
        assert_eq!(bootstrap_ci(&s, mean, 100, 0.95, &mut rng), Some((mean(&s), mean(&s))));
        assert_eq!(bootstrap_ci(&[7.0; 20], median, 100, 0.9, &mut rng), Some((7.0, 7.0)));
        assert_eq!(bootstrap_ci(&[], mean, 100, 0.95, &mut rng), None);
        assert_eq!(bootstrap_ci(&[1.0, 2.0], mean, 0, 0.95, &mut rng), None);
        assert_eq!(bootstrap_ci(&[1.0, 2.0], mean, 10, 1.0, &mut rng), None);
        assert_eq!(bootstrap_ci(&[1.0, 2.0], mean, 10, f64::NAN, &mut rng), None);
    }

    #[test]
    fn bootstrap_is_reproducible_from_the_stream() {
        // `None == None` would pass a broken bootstrap: every value is checked.
        let s = [1.0, 4.0, 2.0, 8.0, 5.0, 7.0];
        let mut stream = ChaCha8Rng::seed_from_u64(9);
        let a = bootstrap_ci(&s, median, 300, 0.9, &mut stream).expect("an interval");
        let b = bootstrap_ci(&s, median, 300, 0.9, &mut ChaCha8Rng::seed_from_u64(9));
        assert_eq!(b, Some(a));
        // A real interval about the median 4.5, within the sample's range.
        let (lo, hi) = a;
        assert!((1.0..4.5).contains(&lo) && hi > 4.5 && hi <= 8.0, "{a:?}");
        // The resamples came from the stream: it has moved on.
        let untouched: u64 = ChaCha8Rng::seed_from_u64(9).random();
        assert_ne!(stream.random::<u64>(), untouched);
    }

    #[test]
    fn mean_band_per_episode_index() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let series = vec![vec![1.0, 10.0, 3.0], vec![1.0, 20.0], vec![1.0, 30.0]];
        let band = bootstrap_mean_band(&series, 500, 0.95, &mut rng);
        assert_eq!(band.len(), 3);
        assert_eq!(band[0], (1.0, 1.0, 1.0));
        let (m, lo, hi) = band[1];
        assert_eq!(m, 20.0);
        assert!((10.0..m).contains(&lo) && hi > m && hi <= 30.0, "{lo} {hi}");
        // Only the first run reached index 2.
        assert_eq!(band[2], (3.0, 3.0, 3.0));
        assert!(bootstrap_mean_band(&[], 100, 0.95, &mut rng).is_empty());
        let broken = bootstrap_mean_band(&series, 0, 0.95, &mut rng);
        assert_eq!(broken[1].0, 20.0);
        assert!(broken[1].1.is_nan() && broken[1].2.is_nan());
    }

    #[test]
    fn converges_at_a_specific_episode() {
        // Episodes 1–3 fail, then the steps settle at 7.
        let mut steps = vec![30, 25, 20, 15, 12];
        steps.extend([7; 35]);
        let mut success = vec![false, false, false, true, true];
        success.extend([true; 35]);
        // Window from 5: 12 + 4·7 = 40 vs 35 → exactly 1 step above, on the band edge
        // (inclusive). Window from 4: 15 + 12 + 3·7 = 48 → 2.6 steps above. So k = 5, and
        // episodes 5 … 40 all succeed.
        assert_eq!(converged_episode(&steps, &success), Some(5));
        // Narrowing the band moves convergence to the first all-7 window.
        let strict = ConvergenceRule { tolerance_steps: 0.5, ..ConvergenceRule::default() };
        assert_eq!(strict.converged_episode(&steps, &success), Some(6));
    }

    #[test]
    fn constant_series_converges_at_one() {
        assert_eq!(converged_episode(&[16; 30], &[true; 30]), Some(1));
        // Exactly the window length: one window, k = 1 = n − w + 1.
        assert_eq!(converged_episode(&[16; 5], &[true; 5]), Some(1));
    }

    #[test]
    fn short_or_mismatched_series_never_converge() {
        assert_eq!(converged_episode(&[7; 4], &[true; 4]), None);
        assert_eq!(converged_episode(&[], &[]), None);
        assert_eq!(converged_episode(&[7; 10], &[true; 9]), None);
    }

    #[test]
    fn low_success_rate_never_converges() {
        // Steps constant, but every fourth episode fails: 75 % < 90 % from any k.
        let success: Vec<bool> = (0..40).map(|i| i % 4 != 3).collect();
        assert_eq!(converged_episode(&[3; 40], &success), None);
    }

    #[test]
    fn oscillating_steps_never_converge() {
        // Steps alternate 4, 12: window averages alternate 7.2 and 8.8, 1.6 apart. One
        // failure at episode 28 keeps the last 5–9 episodes below 90 % success, so the
        // trivial final windows cannot rescue the run; only the oscillation stops the
        // earlier k (from which ≥ 90 % succeed).
        let n = 30;
        let steps: Vec<usize> = (0..n).map(|i| if i % 2 == 0 { 4 } else { 12 }).collect();
        let success: Vec<bool> = (1..=n).map(|e| e != 28).collect();
        assert_eq!(converged_episode(&steps, &success), None);
        // Control: the same successes with steady steps converge from the start.
        assert_eq!(converged_episode(&[8; 30], &success), Some(1));
    }

    #[test]
    fn oscillating_steps_converge_only_at_the_trivial_last_window() {
        // The documented consequence of the definition: all successes, steps oscillating,
        // k = n − w + 1 = 26.
        let steps: Vec<usize> = (0..30).map(|i| if i % 2 == 0 { 4 } else { 12 }).collect();
        assert_eq!(converged_episode(&steps, &[true; 30]), Some(26));
    }

    fn run_with_late_outlier(outlier_steps: usize) -> (Vec<usize>, Vec<bool>) {
        let mut steps = vec![20, 18, 16, 14, 12];
        steps.extend([7; 35]);
        let mut success = vec![true; 40];
        // Episode 25: an exploratory episode that runs long and fails.
        steps[24] = outlier_steps;
        success[24] = false;
        (steps, success)
    }

    #[test]
    fn late_outlier_inside_the_band_keeps_convergence() {
        // 11 steps instead of 7 moves each window containing it by 4/5 = 0.8 step ≤ 1.
        // Window from 5: 12 + 28 = 40 → 1 above, inside. Window from 4: 14 + 12 + 21 = 47.
        let (steps, success) = run_with_late_outlier(11);
        assert_eq!(converged_episode(&steps, &success), Some(5));
    }

    #[test]
    fn late_outlier_outside_the_band_undoes_convergence() {
        // 15 steps moves the windows containing episode 25 (those starting at 21 … 25) by
        // 8/5 = 1.6 steps: convergence only from episode 26, the first window after it.
        let (steps, success) = run_with_late_outlier(15);
        assert_eq!(converged_episode(&steps, &success), Some(26));
    }

    #[test]
    fn rule_from_records_matches_series() {
        use crate::env::Outcome;
        let (steps, success) = run_with_late_outlier(11);
        let records: Vec<EpisodeRecord> = steps
            .iter()
            .zip(&success)
            .enumerate()
            .map(|(i, (&s, &ok))| EpisodeRecord {
                episode: i + 1,
                reward: -1.0,
                steps: s,
                depth_mm: 31.0,
                success: ok,
                max_force_n: 3.0,
                outcome: if ok { Outcome::Success } else { Outcome::StepLimit },
            })
            .collect();
        assert_eq!(ConvergenceRule::default().converged_episode_of(&records), Some(5));
    }

    #[test]
    fn describe_and_validate() {
        let rule = ConvergenceRule::default();
        assert_eq!(
            rule.describe(),
            "Episodes to converge: the first episode k such that every 5-episode moving \
             average of adjustment steps from episode k on stays within ±1 step of the \
             average of the last 5 episodes, and at least 90 % of the episodes from k on \
             succeed."
        );
        let other = ConvergenceRule { window: 10, tolerance_steps: 0.5, success_fraction: 0.95 };
        let text = other.describe();
        assert!(text.contains("10-episode") && text.contains("±0.5 steps"), "{text}");
        assert!(text.contains("95 %"), "{text}");
        assert!(rule.validate("x.toml").is_ok());
        let bad = ConvergenceRule { success_fraction: 1.2, ..rule };
        let msg = bad.validate("x.toml").unwrap_err().to_string();
        assert!(msg.contains("convergence.success_fraction") && msg.contains("1.2"), "{msg}");
        assert!(ConvergenceRule { window: 0, ..rule }.validate("x.toml").is_err());
        assert!(ConvergenceRule { tolerance_steps: -1.0, ..rule }.validate("x.toml").is_err());
        let parsed: ConvergenceRule =
            toml::from_str("window = 5\ntolerance_steps = 1.0\nsuccess_fraction = 0.9").unwrap();
        assert_eq!(parsed, rule);
        assert!(toml::from_str::<ConvergenceRule>("window = 5\nfoo = 1").is_err());
    }
}
