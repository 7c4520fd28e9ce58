//! Mamdani inference: firing strengths, clip levels, and the exact area centroid of the
//! clipped, aggregated output.

use crate::fuzzy::mamdani::{MamdaniSystem, MembershipFunction};

impl MamdaniSystem {
    /// Firing strength of every rule, in order: the minimum of its antecedent
    /// memberships, inputs clamped to their ranges.
    ///
    /// `inputs` follows the order of [`MamdaniSystem::inputs`]. A condition on an
    /// unknown variable or set (a system that failed validation), or on a missing input,
    /// does not match; a NaN input makes the rules that test it NaN.
    pub(crate) fn fire(&self, inputs: &[f64]) -> Vec<f64> {
        debug_assert_eq!(inputs.len(), self.inputs.len(), "one crisp value per input");
        self.rules
            .iter()
            .map(|rule| {
                rule.conditions.iter().fold(1.0_f64, |strength, condition| {
                    let membership = self
                        .inputs
                        .iter()
                        .position(|v| v.name == condition.variable)
                        .and_then(|i| Some((&self.inputs[i], *inputs.get(i)?)))
                        .and_then(|(variable, x)| {
                            let set = variable.set_index(&condition.set)?;
                            Some(variable.sets[set].membership.membership(variable.clamp(x)))
                        })
                        .unwrap_or(0.0);
                    if strength.is_nan() || membership.is_nan() {
                        f64::NAN
                    } else {
                        strength.min(membership)
                    }
                })
            })
            .collect()
    }

    /// Clip level of every output set: the largest strength of the rules concluding it.
    pub(crate) fn clip_levels(&self, inputs: &[f64]) -> Vec<f64> {
        let strengths = self.fire(inputs);
        let mut clips = vec![0.0_f64; self.output.sets.len()];
        for (rule, strength) in self.rules.iter().zip(strengths) {
            if let Some(j) = self.output.set_index(&rule.then) {
                clips[j] = if strength.is_nan() { f64::NAN } else { clips[j].max(strength) };
            }
        }
        clips
    }

    /// The crisp output for crisp `inputs` (in the order of [`MamdaniSystem::inputs`]):
    /// the exact area centroid of the aggregated output, always inside the output range.
    /// When no rule fires, [`MamdaniSystem::default`] or the output range midpoint. NaN
    /// if an input is NaN, so that an upstream bug is not hidden behind a plausible value.
    pub fn infer(&self, inputs: &[f64]) -> f64 {
        if inputs.iter().any(|x| x.is_nan()) {
            return f64::NAN;
        }
        let clips = self.clip_levels(inputs);
        let clipped: Vec<(MembershipFunction, f64)> =
            self.output.sets.iter().zip(clips).map(|(set, clip)| (set.membership, clip)).collect();
        let [lo, hi] = self.output.range;
        match clipped_centroid(&clipped, lo, hi) {
            Some(centroid) => centroid.clamp(lo, hi),
            None => self.fallback(),
        }
    }

    /// What [`MamdaniSystem::infer`] returns when no rule fires.
    pub(crate) fn fallback(&self) -> f64 {
        self.default.unwrap_or(0.5 * (self.output.range[0] + self.output.range[1]))
    }
}

/// Exact area centroid over `[lo, hi]` of `y ↦ max_j min(clip_j, μ_j(y))`, or `None` when
/// that curve has no area (nothing fired).
///
/// The curve is piecewise linear. Its breakpoints are the sets' corners, the points where
/// a set crosses its clip level, and the points where two clipped sets cross; the last
/// kind is found per interval between the first two kinds, where every clipped set is a
/// single line. On each final piece the area and first moment of a line are exact.
fn clipped_centroid(sets: &[(MembershipFunction, f64)], lo: f64, hi: f64) -> Option<f64> {
    let active: Vec<(MembershipFunction, f64)> = sets
        .iter()
        .copied()
        .filter(|&(_, clip)| clip > 0.0)
        .map(|(m, c)| (m, c.min(1.0)))
        .collect();
    if active.is_empty() || lo.is_nan() || hi.is_nan() || lo >= hi {
        return None;
    }
    let mut breaks = vec![lo, hi];
    for (membership, clip) in &active {
        let [a, b, c, d] = membership.corners();
        breaks.extend([a, b, c, d]);
        if *clip < 1.0 {
            if b > a {
                breaks.push(a + clip * (b - a));
            }
            if d > c {
                breaks.push(d - clip * (d - c));
            }
        }
    }
    breaks.retain(|x| x.is_finite());
    for x in &mut breaks {
        *x = x.clamp(lo, hi);
    }
    breaks.sort_by(f64::total_cmp);
    breaks.dedup();

    // Moments about `lo`, which keeps the products small when the range is far from 0.
    let mut area = 0.0;
    let mut moment = 0.0;
    let mut ends: Vec<(f64, f64)> = Vec::with_capacity(active.len());
    let mut cuts: Vec<f64> = Vec::new();
    for w in breaks.windows(2) {
        let (p, q) = (w[0], w[1]);
        let width = q - p;
        if width <= 0.0 {
            continue;
        }
        // Each clipped set is one line on (p, q); sampling it strictly inside and
        // extrapolating gives its one-sided limits at p and q even across a vertical edge.
        ends.clear();
        for (membership, clip) in &active {
            let g1 = membership.membership(p + width / 3.0).min(*clip);
            let g2 = membership.membership(p + 2.0 * width / 3.0).min(*clip);
            ends.push((2.0 * g1 - g2, 2.0 * g2 - g1));
        }
        cuts.clear();
        cuts.extend([0.0, 1.0]);
        for i in 0..ends.len() {
            for j in i + 1..ends.len() {
                let dp = ends[i].0 - ends[j].0;
                let dq = ends[i].1 - ends[j].1;
                if (dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0) {
                    cuts.push(dp / (dp - dq));
                }
            }
        }
        cuts.sort_by(f64::total_cmp);
        let envelope =
            |u: f64| ends.iter().map(|&(gp, gq)| gp + (gq - gp) * u).fold(0.0_f64, f64::max);
        for u in cuts.windows(2) {
            let (u0, u1) = (u[0], u[1]);
            if u1 <= u0 {
                continue;
            }
            let x0 = p - lo + u0 * width;
            let x1 = p - lo + u1 * width;
            let (f0, f1) = (envelope(u0), envelope(u1));
            let dx = x1 - x0;
            area += 0.5 * (f0 + f1) * dx;
            moment += dx / 6.0 * (f0 * (2.0 * x0 + x1) + f1 * (x0 + 2.0 * x1));
        }
    }
    (area > 0.0 && moment.is_finite()).then(|| lo + moment / area)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetric_triangle_gives_its_apex() {
        let triangle = MembershipFunction::Triangle { a: 2.0, b: 5.0, c: 8.0 };
        for clip in [1.0, 0.7, 0.3, 1e-6] {
            let y = clipped_centroid(&[(triangle, clip)], 0.0, 10.0).unwrap();
            assert!((y - 5.0).abs() < 1e-12, "clip {clip}: {y}");
        }
        // A right-angled triangle: centroid one third from the vertical edge.
        let shoulder = MembershipFunction::Triangle { a: 0.0, b: 0.0, c: 6.0 };
        let y = clipped_centroid(&[(shoulder, 1.0)], 0.0, 10.0).unwrap();
        assert!((y - 2.0).abs() < 1e-12, "{y}");
    }

    /// The trapezoid (0, 2, 6, 10) clipped at 1/2: rises on [0, 1], flat 1/2 on
    /// [1, 8], falls on [8, 10]. Area 1/4 + 7/2 + 1/2 = 17/4; moment 1/6 + 63/4 + 13/3
    /// = 81/4; centroid 81/17.
    #[test]
    fn clipped_trapezoid_matches_hand_centroid() {
        let trapezoid = MembershipFunction::Trapezoid { a: 0.0, b: 2.0, c: 6.0, d: 10.0 };
        let y = clipped_centroid(&[(trapezoid, 0.5)], 0.0, 10.0).unwrap();
        assert!((y - 81.0 / 17.0).abs() < 1e-9, "{y}");
    }
}
