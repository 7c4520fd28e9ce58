//! The optimiser of the networks: Adam on a flat parameter vector, and gradient clipping.

/// Adam (Kingma & Ba 2015) with bias correction, on a flat parameter vector.
///
/// The moments and the step run in single precision like the networks; the hyper-parameters
/// and the bias corrections are kept and computed in double precision and rounded once per
/// step.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Adam {
    /// Step size α.
    pub(crate) learning_rate: f64,
    /// Decay of the first-moment estimate (0.9).
    pub(crate) beta1: f64,
    /// Decay of the second-moment estimate (0.999).
    pub(crate) beta2: f64,
    /// Added to √v̂ to avoid division by zero (1e-8).
    pub(crate) epsilon: f64,
    steps: u64,
    m: Vec<f32>,
    v: Vec<f32>,
}

impl Adam {
    /// Adam for `num_params` parameters with β1 0.9, β2 0.999, ε 1e-8.
    pub(crate) fn new(num_params: usize, learning_rate: f64) -> Self {
        Adam {
            learning_rate,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
            steps: 0,
            m: vec![0.0; num_params],
            v: vec![0.0; num_params],
        }
    }

    /// Number of steps taken.
    #[cfg(test)]
    pub(crate) fn steps(&self) -> u64 {
        self.steps
    }

    /// One step: m ← β1·m + (1−β1)·g, v ← β2·v + (1−β2)·g², θ ← θ − α·m̂/(√v̂ + ε) with
    /// m̂ = m/(1−β1ᵗ), v̂ = v/(1−β2ᵗ). A moment that falls below the normal `f32` range is
    /// set to 0 (see `flush_subnormal` for why).
    ///
    /// # Panics
    /// If the lengths differ from `num_params`.
    pub(crate) fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        assert!(
            params.len() == self.m.len() && grads.len() == self.m.len(),
            "Adam length mismatch"
        );
        self.steps += 1;
        // Past 2^20 steps βᵗ is 0 to double precision anyway.
        let t = self.steps.min(1 << 20) as i32;
        let correction1 = 1.0 - self.beta1.powi(t);
        let correction2 = 1.0 - self.beta2.powi(t);
        // α·m̂ = (α/(1−β1ᵗ))·m and v̂ = v·(1/(1−β2ᵗ)): one division and one square root per
        // parameter instead of three divisions (equal to the textbook form within an ulp).
        let (beta1, beta2) = (self.beta1 as f32, self.beta2 as f32);
        let (one_minus_beta1, one_minus_beta2) =
            ((1.0 - self.beta1) as f32, (1.0 - self.beta2) as f32);
        let step_size = (self.learning_rate / correction1) as f32;
        let inv_correction2 = (1.0 / correction2) as f32;
        let epsilon = self.epsilon as f32;
        for (((p, &g), m), v) in params.iter_mut().zip(grads).zip(&mut self.m).zip(&mut self.v) {
            *m = flush_subnormal(beta1 * *m + one_minus_beta1 * g);
            *v = flush_subnormal(beta2 * *v + one_minus_beta2 * g * g);
            *p -= step_size * *m / ((*v * inv_correction2).sqrt() + epsilon);
        }
    }
}

/// `x`, or 0 if it is subnormal. A parameter whose gradient stays 0 (a dead ReLU unit) has
/// moments that decay geometrically into the subnormal range, and every arithmetic operation
/// on a subnormal takes a microcode assist (about a hundred cycles) on Intel cores: without
/// this, Adam took half of a DDPG update. A subnormal m moves its parameter by less than
/// 10⁻²⁹·α (ε = 10⁻⁸ bounds the denominator), and a subnormal v has √v 10¹¹ times below ε,
/// so flushing them changes nothing a run could notice.
#[inline(always)]
fn flush_subnormal(x: f32) -> f32 {
    if x.abs() < f32::MIN_POSITIVE { 0.0 } else { x }
}

/// Scale `grads` down so that its Euclidean norm is at most `max_norm`; returns the norm
/// before clipping.
pub(crate) fn clip_grad_norm(grads: &mut [f32], max_norm: f64) -> f64 {
    // Summed in double precision: thousands of single-precision squares would lose digits.
    let norm = grads.iter().map(|&g| f64::from(g) * f64::from(g)).sum::<f64>().sqrt();
    if norm > max_norm {
        let scale = (max_norm / norm) as f32;
        for g in grads.iter_mut() {
            *g *= scale;
        }
    }
    norm
}
