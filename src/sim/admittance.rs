//! The discrete admittance controller of paper §2.1.2 (docs/model.md §3).
//!
//! Per motion axis the force error ΔF (desired minus measured) drives a virtual
//! mass–damper–spring, ΔX(s)/ΔF(s) = 1 / (M s² + B s + K), discretised with the bilinear
//! (Tustin) transform s = (2/T)(1 − z⁻¹)/(1 + z⁻¹):
//!
//! ```text
//! A·X(k) = T²·(F(k) + 2F(k−1) + F(k−2)) − B'·X(k−1) − C·X(k−2)
//! A = 4M + 2BT + KT²,   B' = 2KT² − 8M,   C = 4M − 2BT + KT²
//! ```
//!
//! The paper's text lost the sign of B' (it prints 8M + 2KT²); the form above is the one
//! the Tustin substitution actually gives, and the tests derive it independently.
//!
//! Units: translation axes take N and return mm (M in N·s²/mm, B in N·s/mm, K in N/mm);
//! rotation axes take N·m and return rad (M in N·m·s²/rad, B in N·m·s/rad, K in N·m/rad).
//! Table 1 uses the same numbers for both.
//!
//! Against a stiff environment the measured force lags the commanded position by one
//! period, and that lag acts as a negative damping k_env·T: the contact loop is stable
//! only while k_env·T < B, whatever K is (see [`loop_gain`], [`contact_spectral_radius`]).

use crate::error::{Result, require_above, require_within};
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

/// The parameters of one admittance axis: virtual inertia, damping, stiffness and the
/// sampling period of the inner control loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdmittanceParams {
    /// Virtual inertia M, N·s²/mm (N·m·s²/rad on rotation axes). Table 1: 0.0001.
    pub mass: f64,
    /// Virtual damping B, N·s/mm (N·m·s/rad on rotation axes). Table 1: 0.02.
    pub damping: f64,
    /// Virtual stiffness K, N/mm (N·m/rad on rotation axes). Table 1: 1; the learners
    /// vary it within [0.1, 4].
    pub stiffness: f64,
    /// Sampling period T of the inner admittance loop, s.
    pub period_s: f64,
}

impl Default for AdmittanceParams {
    /// Table 1 (M = 0.0001, B = 0.02, K = 1) with a 0.25 ms inner period, the one the
    /// experiments run. The force is measured at the pose commanded one cycle earlier, and
    /// that delay acts as a negative damping k_env·T that must stay well below B: against
    /// the default 40 N/mm contact, 40 N/mm × 0.25 ms = 0.01 < B = 0.02 N·s/mm, and the torque
    /// loop's k_env·r²·T = 40 × 1625 × 10⁻³ × 0.25 ms = 0.016 < B_rot = 0.02 N·m·s/rad
    /// (docs/model.md §3.1). At 0.5 ms the torque loop would be unstable above 24.6 N/mm.
    fn default() -> Self {
        AdmittanceParams { mass: 0.0001, damping: 0.02, stiffness: 1.0, period_s: 0.00025 }
    }
}

/// Accepted range of the virtual inertia.
const MASS_RANGE: (f64, f64) = (0.0, 10.0);
/// Accepted range of the virtual damping.
const DAMPING_RANGE: (f64, f64) = (0.0, 100.0);
/// Accepted range of the virtual stiffness.
const STIFFNESS_RANGE: (f64, f64) = (0.0, 1000.0);
/// Accepted range of the inner sampling period, s.
const PERIOD_RANGE: (f64, f64) = (0.0, 0.1);

impl AdmittanceParams {
    /// Check the parameters, naming fields as `admittance.<field>`.
    pub fn validate(&self, file: &str) -> Result<()> {
        self.validate_section(file, "admittance")
    }

    /// Check the parameters, naming fields as `<section>.<field>` so a caller can nest
    /// several parameter sets (e.g. translation and rotation) in one file.
    pub(crate) fn validate_section(&self, file: &str, section: &str) -> Result<()> {
        let field = |name: &str| format!("{section}.{name}");
        let (m, b, k, t) = (MASS_RANGE, DAMPING_RANGE, STIFFNESS_RANGE, PERIOD_RANGE);
        require_above(file, &field("mass"), self.mass, m.0, m.1)?;
        require_within(file, &field("damping"), self.damping, b.0, b.1)?;
        require_above(file, &field("stiffness"), self.stiffness, k.0, k.1)?;
        require_above(file, &field("period_s"), self.period_s, t.0, t.1)?;
        Ok(())
    }

    /// The same parameters with stiffness `k`.
    pub fn with_stiffness(self, k: f64) -> Self {
        AdmittanceParams { stiffness: k, ..self }
    }

    /// The Tustin coefficients (A, B', C) of these parameters.
    pub fn coefficients(&self) -> (f64, f64, f64) {
        let (m, b, k, t) = (self.mass, self.damping, self.stiffness, self.period_s);
        let t2 = t * t;
        (4.0 * m + 2.0 * b * t + k * t2, 2.0 * k * t2 - 8.0 * m, 4.0 * m - 2.0 * b * t + k * t2)
    }

    /// Damping ratio ζ = B / (2√(MK)) of the continuous model; 1 for Table 1.
    pub fn damping_ratio(&self) -> f64 {
        self.damping / (2.0 * (self.mass * self.stiffness).sqrt())
    }

    /// Undamped natural frequency ωn = √(K/M) of the continuous model, rad/s.
    pub fn natural_frequency(&self) -> f64 {
        (self.stiffness / self.mass).sqrt()
    }

    /// Steady-state displacement per unit force error, 1/K (mm/N or rad/(N·m)).
    pub fn static_gain(&self) -> f64 {
        1.0 / self.stiffness
    }
}

/// The loop gain k_env·T²/A of the admittance closed through an environment of stiffness
/// `k_env` (N/mm, or N·m/rad on a rotation axis): the displacement the admittance makes
/// in one sample per unit of displacement fed back as force.
///
/// It must stay well below 1 (≈ 0.11 for Table 1 at T = 1 ms and k_env = 50 N/mm), but
/// that is **not sufficient**: the measured force always lags the commanded position by
/// one sampling period, and that delay acts like a negative damping k_env·T. The loop is
/// only stable while k_env·T < B (≈ 0.02 N·s/mm with Table 1, whatever K is), i.e. at
/// T = 1 ms up to k_env ≈ 20 N/mm, at k_env = 50 N/mm only for T below ≈ 0.4 ms. Use
/// [`contact_spectral_radius`] or [`max_stable_env_stiffness`] to check a configuration.
pub fn loop_gain(k_env: f64, params: &AdmittanceParams) -> f64 {
    let (a, _, _) = params.coefficients();
    k_env * params.period_s * params.period_s / a
}

/// Check the contact loop's stability rule k_env·T < B (see [`loop_gain`]) for an axis of
/// `params` named `section` (e.g. `control.translation`) against the environment stiffness
/// `k_env` of the field `k_field`; the message gives the formula and the numbers.
///
/// # Errors
/// [`crate::error::Error::Config`] for `section.damping` when the rule fails (B = 0
/// included: an undamped admittance is unstable against any contact).
pub(crate) fn check_contact_stability(
    file: &str,
    section: &str,
    params: &AdmittanceParams,
    k_field: &str,
    k_env: f64,
) -> Result<()> {
    let (t, b) = (params.period_s, params.damping);
    let delay = k_env * t;
    let stable = delay.is_finite() && delay < b;
    // Scientific notation past a million, so that 1e300 is not printed with 300 digits.
    let num = |v: f64| if v.abs() >= 1e6 { format!("{v:e}") } else { format!("{v}") };
    let (k_env, delay) = (num(k_env), num(delay));
    crate::error::require(
        file,
        &format!("{section}.damping"),
        stable,
        format!(
            "the contact loop is unstable: it needs k_env·T < B, but {k_field} × \
             {section}.period_s = {k_env} N/mm × {t} s = {delay} N·s/mm is not below \
             {section}.damping = {b} N·s/mm (the force is measured one cycle late, which acts \
             as a negative damping k_env·T; lower the contact stiffness or the period, or \
             raise the damping)"
        ),
    )
}

/// The torque loop's stability rule, the rotational form of [`check_contact_stability`]:
/// k_env·r²·T < B_rot. A contact of normal stiffness k_env at a lever r from the
/// compliance centre (the peg tip) turns a rotation δθ into a displacement r·δθ there and
/// a torque k_env·r²·δθ back: the rotation axes meet a spring of stiffness k_env·r², one
/// cycle late, as the translation meets k_env. The longest lever of a contact on the peg
/// is its top rim, r = √(L² + (d/2)²) (`lever_mm`); k_env in N/mm and r in mm give
/// N·mm/rad, 10⁻³ N·m/rad. With the defaults (40 N/mm, r = 40.3 mm, T = 0.25 ms) the loop
/// delay is 0.016 N·m·s/rad against B_rot = 0.02: this rule, not the translation's, bounds
/// k_env first (at T = 0.5 ms it would stop k_env at 24.6 N/mm, against the translation's 40).
///
/// # Errors
/// [`crate::error::Error::Config`] for `control.rotation.damping` when the rule fails (a
/// damping ≤ 0 included).
pub(crate) fn check_torque_stability(
    file: &str,
    params: &AdmittanceParams,
    k_env: f64,
    lever_mm: f64,
) -> Result<()> {
    let (t, b) = (params.period_s, params.damping);
    let k_rot = k_env * lever_mm * lever_mm * 1e-3;
    let delay = k_rot * t;
    let stable = delay.is_finite() && b > 0.0 && delay < b;
    let num = |v: f64| if v.abs() >= 1e6 { format!("{v:e}") } else { format!("{v:.4}") };
    crate::error::require(
        file,
        "control.rotation.damping",
        stable,
        format!(
            "the torque loop is unstable: it needs B_rot > 0 and k_env·r²·T < B_rot, with r = \
             √(L² + (d/2)²) = {} mm the longest lever of a contact about the peg tip, but \
             contact.stiffness_n_per_mm × r² × control.rotation.period_s = {} N/mm × {} mm² × \
             {t} s = {} N·m·s/rad is not below control.rotation.damping = {b} N·m·s/rad (lower \
             the contact stiffness or the period, or raise the damping)",
            num(lever_mm),
            num(k_env),
            num(lever_mm * lever_mm),
            num(delay)
        ),
    )
}

/// The spectral radius of the linearised contact loop: the admittance of `params`
/// pressed against a spring of stiffness `k_env`, with the force measured at the
/// position commanded in the previous cycle (the sensor cannot see the new position
/// before the robot has moved there).
///
/// Closing F(k) = F_d − k_env·X(k−1) around the Tustin recursion gives the characteristic
/// polynomial A z³ + (B' + k_env T²) z² + (C + 2 k_env T²) z + k_env T²; the loop is stable
/// when all its roots lie inside the unit circle, i.e. when the value returned is below 1.
/// An oscillation decays by the factor ρ per cycle, so −1/ln ρ is its decay time in
/// cycles; values close to 1 mean a long ringing.
pub fn contact_spectral_radius(k_env: f64, params: &AdmittanceParams) -> f64 {
    let (a, b_prime, c) = params.coefficients();
    let g = k_env * params.period_s * params.period_s;
    let (p2, p1, p0) = ((b_prime + g) / a, (c + 2.0 * g) / a, g / a);
    // Companion matrix of z³ + p2 z² + p1 z + p0.
    let companion = Matrix3::new(-p2, -p1, -p0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    companion.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
}

/// The largest environment stiffness (N/mm or N·m/rad) the contact loop of `params`
/// stays stable against, found by bisection on [`contact_spectral_radius`] up to
/// 10⁶; close to B/T (see [`loop_gain`]).
pub fn max_stable_env_stiffness(params: &AdmittanceParams) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0e6);
    if contact_spectral_radius(hi, params) < 1.0 {
        return hi;
    }
    // The radius crosses 1 once as k_env grows (the delay's negative damping grows with
    // it), so bisection finds the boundary.
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if contact_spectral_radius(mid, params) < 1.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// One admittance axis: the Tustin recursion with its two-sample history.
#[derive(Debug, Clone, PartialEq)]
pub struct AdmittanceAxis {
    params: AdmittanceParams,
    a: f64,
    b_prime: f64,
    c: f64,
    /// T² and 1 / A, for the recursion.
    t2: f64,
    inv_a: f64,
    /// X(k−1), X(k−2).
    x_hist: [f64; 2],
    /// F(k−1), F(k−2).
    f_hist: [f64; 2],
}

impl AdmittanceAxis {
    /// An axis at rest (zero history) with parameters `params`.
    pub fn new(params: AdmittanceParams) -> Self {
        let (a, b_prime, c) = params.coefficients();
        let t2 = params.period_s * params.period_s;
        AdmittanceAxis {
            params,
            a,
            b_prime,
            c,
            t2,
            inv_a: 1.0 / a,
            x_hist: [0.0; 2],
            f_hist: [0.0; 2],
        }
    }

    /// Advance one sampling period with force error `force_error` = F(k) (desired minus
    /// measured, N or N·m) and return the displacement X(k) from the rest position at the
    /// last reset (mm or rad).
    pub fn update(&mut self, force_error: f64) -> f64 {
        let [x1, x2] = self.x_hist;
        let [f1, f2] = self.f_hist;
        let x = (self.t2 * (force_error + 2.0 * f1 + f2) - self.b_prime * x1 - self.c * x2)
            * self.inv_a;
        self.x_hist = [x, x1];
        self.f_hist = [force_error, f1];
        x
    }

    /// Forget the history: X and F of the previous two samples become zero, so the next
    /// displacement is measured from the current position.
    pub fn reset(&mut self) {
        self.x_hist = [0.0; 2];
        self.f_hist = [0.0; 2];
    }

    /// Move the spring's rest point to the current displacement and return that
    /// displacement. The velocity X(k−1) − X(k−2) and the force history are kept, so the
    /// commanded motion carries on: this starts an adjustment step from where the previous
    /// one left the command, without stopping it.
    pub fn rebase(&mut self) -> f64 {
        let [x1, x2] = self.x_hist;
        self.x_hist = [0.0, x2 - x1];
        x1
    }

    /// Clamp the last displacement X(k−1) into [−limit, limit]: anti-windup where the
    /// command is held at a limit, so that the filter's state is the displacement actually
    /// commanded and [`rebase`](Self::rebase) carries the command's real speed, not that of
    /// an internal state that ran on past the limit.
    pub fn saturate(&mut self, limit: f64) {
        self.x_hist[0] = self.x_hist[0].clamp(-limit, limit);
    }

    /// Set the last displacement X(k−1) to `x`: the filter takes as its own the motion that
    /// was executed when the robot could not follow its output (anti-windup against the
    /// robot's speed and acceleration limits), so that it yields from where the peg is, not
    /// from where a command that ran ahead of the robot would have taken it.
    pub fn hold(&mut self, x: f64) {
        self.x_hist[0] = x;
    }

    /// Change the stiffness to `k` (must be positive and finite), recomputing A, B', C.
    /// The history is kept: the variable-stiffness learners switch K between adjustment
    /// steps without a jump in the filter state.
    pub fn set_stiffness(&mut self, k: f64) {
        self.params.stiffness = k;
        let (a, b_prime, c) = self.params.coefficients();
        self.a = a;
        self.inv_a = 1.0 / a;
        self.b_prime = b_prime;
        self.c = c;
    }

    /// The current parameters.
    pub fn params(&self) -> &AdmittanceParams {
        &self.params
    }

    /// The current Tustin coefficients (A, B', C).
    pub fn coefficients(&self) -> (f64, f64, f64) {
        (self.a, self.b_prime, self.c)
    }

    /// The last displacement X(k−1) returned by [`update`](Self::update) (0 after a reset).
    pub fn displacement(&self) -> f64 {
        self.x_hist[0]
    }

    /// Damping ratio of the current parameters.
    pub fn damping_ratio(&self) -> f64 {
        self.params.damping_ratio()
    }

    /// Natural frequency of the current parameters, rad/s.
    pub fn natural_frequency(&self) -> f64 {
        self.params.natural_frequency()
    }

    /// Steady-state displacement per unit force error, 1/K.
    pub fn static_gain(&self) -> f64 {
        self.params.static_gain()
    }
}

/// The five controlled motion axes, in the order of [`Admittance5`]'s arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// Translation along X, mm.
    X = 0,
    /// Translation along Y, mm.
    Y = 1,
    /// Translation along Z, mm.
    Z = 2,
    /// Rotation about X, rad.
    Rx = 3,
    /// Rotation about Y, rad.
    Ry = 4,
}

impl Axis {
    /// All five axes in array order.
    pub const ALL: [Axis; 5] = [Axis::X, Axis::Y, Axis::Z, Axis::Rx, Axis::Ry];
}

/// The admittance of the five motion dimensions (x, y, z, rx, ry); rotation about z is
/// not controlled (docs/model.md §1).
#[derive(Debug, Clone, PartialEq)]
pub struct Admittance5 {
    axes: [AdmittanceAxis; 5],
}

impl Admittance5 {
    /// Three translation axes with `translation` and two rotation axes with `rotation`.
    pub fn new(translation: AdmittanceParams, rotation: AdmittanceParams) -> Self {
        let t = AdmittanceAxis::new(translation);
        let r = AdmittanceAxis::new(rotation);
        Admittance5 { axes: [t.clone(), t.clone(), t, r.clone(), r] }
    }

    /// Advance every axis one period with the force errors `[Fx, Fy, Fz, Mx, My]`
    /// (N, N·m) and return the displacements `[x, y, z, rx, ry]` (mm, rad).
    pub fn update(&mut self, force_error: [f64; 5]) -> [f64; 5] {
        std::array::from_fn(|i| self.axes[i].update(force_error[i]))
    }

    /// [`AdmittanceAxis::rebase`] on every axis: the displacements the rest points moved by.
    pub fn rebase(&mut self) -> [f64; 5] {
        let mut shift = [0.0; 5];
        for (s, axis) in shift.iter_mut().zip(self.axes.iter_mut()) {
            *s = axis.rebase();
        }
        shift
    }

    /// [`AdmittanceAxis::saturate`] on the axis at index `i` (x, y, z, rx, ry).
    pub fn saturate(&mut self, i: usize, limit: f64) {
        self.axes[i].saturate(limit);
    }

    /// [`AdmittanceAxis::hold`] on the axis at index `i` (x, y, z, rx, ry).
    pub fn hold(&mut self, i: usize, x: f64) {
        self.axes[i].hold(x);
    }

    /// Forget the history of every axis.
    pub fn reset(&mut self) {
        self.axes.iter_mut().for_each(AdmittanceAxis::reset);
    }

    /// Set the stiffness of one axis.
    pub fn set_stiffness(&mut self, axis: Axis, k: f64) {
        self.axes[axis as usize].set_stiffness(k);
    }

    /// Set one stiffness on all five axes (SARSA's and the fuzzy controller's action).
    pub fn set_stiffness_all(&mut self, k: f64) {
        self.axes.iter_mut().for_each(|a| a.set_stiffness(k));
    }

    /// Set DDPG's action: `k1` on x and y, `k2` on z, `k3` on rx and ry.
    pub fn set_stiffness_groups(&mut self, k1: f64, k2: f64, k3: f64) {
        for (axis, k) in
            [(Axis::X, k1), (Axis::Y, k1), (Axis::Z, k2), (Axis::Rx, k3), (Axis::Ry, k3)]
        {
            self.set_stiffness(axis, k);
        }
    }

    /// One axis.
    pub fn axis(&self, axis: Axis) -> &AdmittanceAxis {
        &self.axes[axis as usize]
    }

    /// The current stiffness of every axis, in array order.
    pub fn stiffness(&self) -> [f64; 5] {
        std::array::from_fn(|i| self.axes[i].params().stiffness)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE1: AdmittanceParams =
        AdmittanceParams { mass: 0.0001, damping: 0.02, stiffness: 1.0, period_s: 0.001 };

    /// Product of two polynomials in z⁻¹ (coefficient i multiplies z⁻ⁱ).
    fn poly_mul(p: &[f64], q: &[f64]) -> Vec<f64> {
        let mut r = vec![0.0; p.len() + q.len() - 1];
        for (i, a) in p.iter().enumerate() {
            for (j, b) in q.iter().enumerate() {
                r[i + j] += a * b;
            }
        }
        r
    }

    fn poly_add(p: &[f64], q: &[f64]) -> Vec<f64> {
        (0..p.len().max(q.len()))
            .map(|i| p.get(i).unwrap_or(&0.0) + q.get(i).unwrap_or(&0.0))
            .collect()
    }

    fn poly_scale(p: &[f64], s: f64) -> Vec<f64> {
        p.iter().map(|a| a * s).collect()
    }

    /// Numerator and denominator in z⁻¹ of 1/(Ms² + Bs + K) after substituting
    /// s = (2/T)(1 − z⁻¹)/(1 + z⁻¹) and multiplying through by T²(1 + z⁻¹)².
    fn tustin_by_substitution(p: &AdmittanceParams) -> (Vec<f64>, Vec<f64>) {
        let (m, b, k, t) = (p.mass, p.damping, p.stiffness, p.period_s);
        let minus = [1.0, -1.0];
        let plus = [1.0, 1.0];
        // T²s² → 4(1 − q)², T²s → 2T(1 − q)(1 + q), T² → T²(1 + q)².
        let s2 = poly_scale(&poly_mul(&minus, &minus), 4.0);
        let s1 = poly_scale(&poly_mul(&minus, &plus), 2.0 * t);
        let s0 = poly_scale(&poly_mul(&plus, &plus), t * t);
        let den =
            poly_add(&poly_add(&poly_scale(&s2, m), &poly_scale(&s1, b)), &poly_scale(&s0, k));
        (s0, den)
    }

    #[test]
    fn coefficients_are_the_tustin_transform() {
        for k in [0.1, 1.0, 1.5, 2.0, 4.0] {
            for t in [0.0005, 0.001, 0.002, 0.01] {
                let p = AdmittanceParams { stiffness: k, period_s: t, ..TABLE1 };
                let (num, den) = tustin_by_substitution(&p);
                let axis = AdmittanceAxis::new(p);
                let (a, b_prime, c) = axis.coefficients();
                let scale = a.abs();
                assert!((den[0] - a).abs() < 1e-12 * scale, "A at K={k} T={t}");
                assert!((den[1] - b_prime).abs() < 1e-12 * scale, "B' at K={k} T={t}");
                assert!((den[2] - c).abs() < 1e-12 * scale, "C at K={k} T={t}");
                // The recursion's numerator T²(1 + 2z⁻¹ + z⁻²).
                assert_eq!(num.len(), 3);
                for (n, w) in num.iter().zip([1.0, 2.0, 1.0]) {
                    assert!((n - w * t * t).abs() < 1e-18);
                }
            }
        }
    }

    /// The recursion's frequency response at ω equals the continuous one at the
    /// prewarped frequency (2/T)·tan(ωT/2), which is what the bilinear map does.
    #[test]
    fn frequency_response_matches_prewarped_continuous() {
        type C = nalgebra::Complex<f64>;
        for k in [0.1, 1.0, 4.0] {
            let p = AdmittanceParams { stiffness: k, ..TABLE1 };
            let (a, b_prime, c) = p.coefficients();
            let t = p.period_s;
            for omega in [1.0, 30.0, 100.0, 300.0, 1000.0, 2500.0] {
                let q = C::from_polar(1.0, -omega * t); // z⁻¹ on the unit circle
                let h_discrete = (C::new(1.0, 0.0) + q * 2.0 + q * q) * (t * t)
                    / (C::new(a, 0.0) + q * b_prime + q * q * c);
                let w = 2.0 / t * (omega * t / 2.0).tan();
                let s = C::new(0.0, w);
                let h_continuous = C::new(1.0, 0.0) / (s * s * p.mass + s * p.damping + k);
                let err = (h_discrete - h_continuous).norm() / h_continuous.norm();
                assert!(err < 1e-9, "K={k} ω={omega}: relative error {err}");
            }
        }
    }

    /// The continuous unit-force step response of 1/(Ms² + Bs + K) at time t.
    fn continuous_step(p: &AdmittanceParams, t: f64) -> f64 {
        let zeta = p.damping_ratio();
        let wn = p.natural_frequency();
        let x_inf = p.static_gain();
        if (zeta - 1.0).abs() < 1e-12 {
            x_inf * (1.0 - (-wn * t).exp() * (1.0 + wn * t))
        } else if zeta < 1.0 {
            let wd = wn * (1.0 - zeta * zeta).sqrt();
            let decay = (-zeta * wn * t).exp();
            x_inf
                * (1.0
                    - decay * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin()))
        } else {
            let r = (zeta * zeta - 1.0).sqrt();
            let (s1, s2) = (-wn * (zeta - r), -wn * (zeta + r));
            x_inf * (1.0 + (s2 * (s1 * t).exp() - s1 * (s2 * t).exp()) / (s1 - s2))
        }
    }

    /// The discrete response to a force step of `f0` applied from k = 0 on.
    fn discrete_step(p: &AdmittanceParams, f0: f64, n: usize) -> Vec<f64> {
        let mut axis = AdmittanceAxis::new(*p);
        (0..n).map(|_| axis.update(f0)).collect()
    }

    #[test]
    fn step_response_settles_and_overshoots_as_the_damping_ratio_says() {
        let f0 = 5.0;
        let p = AdmittanceParams { stiffness: 4.0, ..TABLE1 };
        assert!((p.damping_ratio() - 0.5).abs() < 1e-12);
        let x = discrete_step(&p, f0, 1000);
        let x_inf = f0 / p.stiffness;
        assert!((x[999] - x_inf).abs() < 1e-9 * x_inf, "settles at ΔF/K");
        let peak = x.iter().cloned().fold(f64::MIN, f64::max);
        let overshoot = (peak - x_inf) / x_inf;
        let zeta = p.damping_ratio();
        let expected = (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        assert!((overshoot - expected).abs() < 0.01, "overshoot {overshoot} vs {expected}");

        // Sample by sample against the analytic continuous response. Tustin sees the
        // step as a ramp from F(−1) = 0 to F(0) = F0, i.e. a step half a sample early, so
        // X(k) matches the continuous response at (k + ½)T to second order; at kT it
        // differs by about ½T times the velocity.
        for params in [p, TABLE1, AdmittanceParams { stiffness: 0.1, ..TABLE1 }] {
            let x = discrete_step(&params, f0, 1000);
            let x_inf = f0 / params.stiffness;
            let t = params.period_s;
            let max_err = |shift: f64| {
                x.iter()
                    .enumerate()
                    .map(|(k, xk)| {
                        (xk - f0 * continuous_step(&params, (k as f64 + shift) * t)).abs()
                    })
                    .fold(0.0, f64::max)
            };
            let (aligned, at_kt) = (max_err(0.5), max_err(0.0));
            assert!(
                aligned < 0.006 * x_inf,
                "K={}: max error {aligned} of {x_inf}",
                params.stiffness
            );
            assert!(at_kt < 0.06 * x_inf, "K={}: max error {at_kt} of {x_inf}", params.stiffness);
        }
    }

    #[test]
    fn critically_damped_table1_does_not_overshoot() {
        assert!((TABLE1.damping_ratio() - 1.0).abs() < 1e-12);
        let x = discrete_step(&TABLE1, 5.0, 2000);
        let x_inf = 5.0 / TABLE1.stiffness;
        assert!(x.iter().all(|&v| v <= x_inf * (1.0 + 1e-9)), "no overshoot at ζ = 1");
        assert!(x.windows(2).all(|w| w[1] >= w[0] - 1e-12), "monotone rise");
        assert!((x[1999] - x_inf).abs() < 1e-9);
    }

    /// Desired pushing force minus the reaction of a 1-D wall at `wall_mm`, the
    /// admittance closing the loop; returns the displacements of every cycle.
    fn against_wall(
        p: &AdmittanceParams,
        k_env: f64,
        wall_mm: f64,
        f_desired: f64,
        n: usize,
    ) -> Vec<f64> {
        let mut axis = AdmittanceAxis::new(*p);
        let mut x = 0.0;
        (0..n)
            .map(|_| {
                // The sensor measures at the position reached in the previous cycle.
                let contact = -k_env * (x - wall_mm).max(0.0);
                x = axis.update(f_desired + contact);
                x
            })
            .collect()
    }

    /// Equilibrium of K·x = F_d − k_env·(x − wall), or the free-space one if the wall is
    /// never reached.
    fn equilibrium(k: f64, k_env: f64, wall: f64, f_desired: f64) -> f64 {
        let free = f_desired / k;
        if free <= wall { free } else { (f_desired + k_env * wall) / (k + k_env) }
    }

    /// Maxima of |x − x*| over consecutive windows of `w` cycles.
    fn envelope(x: &[f64], x_star: f64, w: usize) -> Vec<f64> {
        x.chunks(w).map(|c| c.iter().map(|v| (v - x_star).abs()).fold(0.0, f64::max)).collect()
    }

    /// Run the wall loop for every stiffness of the action set and check that the
    /// oscillation decays and the contact force settles where statics put it.
    fn assert_stable_against_wall(t: f64, k_env: f64) {
        let f_desired = 5.0;
        for wall in [0.0, 0.3] {
            for k in [0.1, 1.0, 1.5, 2.0, 4.0] {
                let p = AdmittanceParams { stiffness: k, period_s: t, ..TABLE1 };
                assert!(loop_gain(k_env, &p) < 0.2, "K={k}: gain {}", loop_gain(k_env, &p));
                let rho = contact_spectral_radius(k_env, &p);
                assert!(rho < 0.995, "T={t} k_env={k_env} K={k}: spectral radius {rho}");
                let x = against_wall(&p, k_env, wall, f_desired, 1000);
                let x_star = equilibrium(k, k_env, wall, f_desired);
                let env = envelope(&x, x_star, 100);
                for (i, pair) in env.windows(2).enumerate() {
                    assert!(
                        pair[1] <= 0.5 * pair[0] || pair[1] < 1e-9,
                        "T={t} k_env={k_env} K={k} wall={wall}: envelope window {} = {} after {}",
                        i + 1,
                        pair[1],
                        pair[0]
                    );
                }
                let force = k_env * (x[999] - wall).max(0.0);
                let expected = k_env * (f_desired - k * wall) / (k + k_env);
                assert!((force - expected).abs() < 1e-3, "K={k}: force {force} vs {expected}");
                if wall == 0.0 {
                    // A stiff wall takes nearly all of the desired force.
                    assert!((force - f_desired).abs() < 0.3 * f_desired, "K={k}: {force} N");
                }
            }
        }
    }

    #[test]
    fn contact_loop_is_stable_for_every_stiffness_of_the_action_set() {
        // (T, k_env) with k_env·T at most half of B = 0.02 N·s/mm.
        assert_stable_against_wall(0.001, 10.0);
        assert_stable_against_wall(0.0002, 50.0);
    }

    #[test]
    fn a_too_stiff_or_too_slow_loop_grows() {
        let f_desired = 5.0;
        // The last pair is the project's first plan (T = 1 ms, k_env = 50 N/mm; see
        // docs/measurements.md): loop gain 0.11, yet k_env·T = 0.05 > B = 0.02, so the
        // delayed contact loop is unstable.
        for (k_env, t) in [(2000.0, 0.001), (50.0, 0.005), (50.0, 0.001)] {
            let p = AdmittanceParams { period_s: t, ..TABLE1 };
            assert!(contact_spectral_radius(k_env, &p) > 1.0);
            let x = against_wall(&p, k_env, 0.0, f_desired, 1000);
            let x_star = equilibrium(p.stiffness, k_env, 0.0, f_desired);
            let env = envelope(&x, x_star, 100);
            // Starting at rest, |x − x*| is x* at first. The wall only pushes, so the peg
            // ends up bouncing on it rather than diverging to infinity; the oscillation
            // must have grown far beyond that first deviation and not died out.
            assert!(
                env[9] > 5.0 * x_star.abs() && env[9] > 0.5 * env[0],
                "k_env={k_env} T={t}: x* = {x_star}, envelope {env:?} did not grow"
            );
        }
    }

    #[test]
    fn stability_boundary_is_where_the_delay_cancels_the_damping() {
        for t in [0.0002, 0.0005, 0.001, 0.002] {
            for k in [0.1, 1.0, 4.0] {
                let p = AdmittanceParams { stiffness: k, period_s: t, ..TABLE1 };
                let k_max = max_stable_env_stiffness(&p);
                let ratio = k_max * t / p.damping;
                assert!((ratio - 1.0).abs() < 0.15, "T={t} K={k}: k_max·T/B = {ratio}");
                assert!(contact_spectral_radius(0.98 * k_max, &p) < 1.0);
                assert!(contact_spectral_radius(1.02 * k_max, &p) > 1.0);
                // Without damping there is nothing to cancel the delay.
                let undamped = AdmittanceParams { damping: 0.0, ..p };
                assert!(contact_spectral_radius(1.0, &undamped) >= 1.0);
            }
        }
    }

    #[test]
    fn set_stiffness_keeps_history_and_reset_clears_it() {
        let mut axis = AdmittanceAxis::new(TABLE1);
        for _ in 0..50 {
            axis.update(1.0);
        }
        let before = axis.displacement();
        axis.set_stiffness(4.0);
        assert_eq!(axis.coefficients(), TABLE1.with_stiffness(4.0).coefficients());
        assert_eq!(axis.displacement(), before);
        // Continuing from the history: the next step moves little, not a jump to zero.
        let next = axis.update(1.0);
        assert!((next - before).abs() < 0.05 * before);
        axis.reset();
        assert_eq!(axis.displacement(), 0.0);
        let fresh = AdmittanceAxis::new(TABLE1.with_stiffness(4.0)).update(1.0);
        assert_eq!(axis.update(1.0), fresh);
    }

    #[test]
    fn table1_characteristics() {
        assert!((TABLE1.natural_frequency() - 100.0).abs() < 1e-9);
        assert!((TABLE1.static_gain() - 1.0).abs() < 1e-12);
        let g = loop_gain(50.0, &TABLE1);
        assert!((g - 50.0e-6 / 4.41e-4).abs() < 1e-12);
    }

    #[test]
    fn five_axes_set_their_stiffness_in_groups() {
        let mut adm = Admittance5::new(TABLE1, TABLE1);
        adm.set_stiffness_groups(0.5, 2.0, 4.0);
        assert_eq!(adm.stiffness(), [0.5, 0.5, 2.0, 4.0, 4.0]);
        let mut x = [0.0; 5];
        for _ in 0..2000 {
            x = adm.update([1.0; 5]);
        }
        for (xi, k) in x.iter().zip(adm.stiffness()) {
            assert!((xi - 1.0 / k).abs() < 1e-6);
        }
        adm.set_stiffness_all(1.0);
        adm.reset();
        assert!(Axis::ALL.iter().all(|&a| adm.axis(a).displacement() == 0.0));
        assert_eq!(adm.stiffness(), [1.0; 5]);
    }

    #[test]
    fn validation_names_the_field() {
        assert!(AdmittanceParams::default().validate("a.toml").is_ok());
        let bad = AdmittanceParams { stiffness: 0.0, ..TABLE1 };
        let msg = bad.validate("a.toml").unwrap_err().to_string();
        assert!(msg.contains("admittance.stiffness") && msg.contains("a.toml"), "{msg}");
        let bad = AdmittanceParams { period_s: f64::NAN, ..TABLE1 };
        assert!(
            bad.validate_section("a.toml", "control.rotation")
                .unwrap_err()
                .to_string()
                .contains("control.rotation.period_s")
        );
        let bad = AdmittanceParams { damping: -1.0, ..TABLE1 };
        assert!(bad.validate("a.toml").is_err());
        let parsed: std::result::Result<AdmittanceParams, _> = toml::from_str(
            "mass = 1e-4\ndamping = 0.02\nstiffness = 1\nperiod_s = 0.001\nextra = 1",
        );
        assert!(parsed.is_err(), "unknown fields are rejected");
    }

    /// Held at a limit, the filter keeps the commanded displacement (anti-windup), so a
    /// rebase afterwards carries the command's speed at the limit, zero, and not the speed
    /// of a state that ran on past it.
    #[test]
    fn saturating_at_a_limit_keeps_the_filter_on_the_command() {
        let params = AdmittanceParams { stiffness: 0.1, ..AdmittanceParams::default() };
        let mut free = AdmittanceAxis::new(params);
        let mut held = AdmittanceAxis::new(params);
        for _ in 0..200 {
            free.update(-5.0);
            if held.update(-5.0).abs() > 1.0 {
                held.saturate(1.0);
            }
        }
        assert!(free.displacement() < -5.0, "the free filter runs on: {}", free.displacement());
        assert_eq!(held.displacement(), -1.0);
        held.rebase();
        // The next output starts from the limit at rest: a small step, not a jump at speed.
        let next = held.update(-5.0);
        let mut unsaturated = free.clone();
        unsaturated.rebase();
        let runaway = unsaturated.update(-5.0);
        assert!(next.abs() < runaway.abs(), "held {next} vs free {runaway}");
    }
}
