//! The paper's rows of Table 3: its Table 3 and the numbers of its text (§3.2–3.5).

use crate::config::kind::ExperimentKind;

/// A row of Table 3 as the paper reports it. Ranges are `(low, high)`, a single value has
/// low = high; `None` where the paper gives no number.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperRow {
    /// The method, as the paper names it.
    pub method: &'static str,
    /// Our experiment it corresponds to, if any (the references \[13\], \[15\] have none).
    pub experiment: Option<ExperimentKind>,
    /// Clearance, mm.
    pub clearance_mm: f64,
    /// Episodes to converge.
    pub episodes_to_converge: Option<f64>,
    /// Adjustment steps after convergence.
    pub steps: Option<(f64, f64)>,
    /// Success rate (fraction) of the trained or fixed controller.
    pub success: Option<(f64, f64)>,
    /// Cumulative reward per episode after convergence (read off the paper's figures).
    pub reward: Option<f64>,
    /// What the paper says where it gives words instead of numbers.
    pub note: &'static str,
}

/// The paper's rows (Table 3 and the text of §3.2–3.5; docs/model.md §5).
pub fn paper_rows() -> Vec<PaperRow> {
    use ExperimentKind::*;
    vec![
        PaperRow {
            method: "Position control (paper)",
            experiment: Some(Position),
            clearance_mm: 3.0,
            episodes_to_converge: None,
            steps: None,
            success: None,
            reward: None,
            note: "failures in the first 3 steps, no convergence, very low success, reward oscillating",
        },
        PaperRow {
            method: "Fuzzy control (paper)",
            experiment: Some(Fuzzy),
            clearance_mm: 3.0,
            episodes_to_converge: None,
            steps: Some((16.0, 16.0)),
            success: Some((1.0, 1.0)),
            reward: Some(-10.0),
            note: "no learning; steps and reward approximate (Fig. 8)",
        },
        PaperRow {
            method: "Fuzzy SARSA (paper)",
            experiment: Some(Sarsa),
            clearance_mm: 3.0,
            episodes_to_converge: Some(23.0),
            steps: Some((7.0, 8.0)),
            success: Some((1.0, 1.0)),
            reward: Some(-2.8),
            note: "Table 3; the text says convergence begins at the 6th episode; reward approximate (Fig. 9)",
        },
        PaperRow {
            method: "Fuzzy DDPG (paper)",
            experiment: Some(Ddpg),
            clearance_mm: 3.0,
            episodes_to_converge: Some(25.0),
            steps: Some((7.0, 8.0)),
            success: Some((1.0, 1.0)),
            reward: Some(-0.2),
            note: "Table 3; replay memory fills in about 14 episodes; reward approximate (Fig. 12)",
        },
        PaperRow {
            method: "Fuzzy Q-learning [13]",
            experiment: None,
            clearance_mm: 1.0,
            episodes_to_converge: Some(160.0),
            steps: Some((26.0, 26.0)),
            success: Some((1.0, 1.0)),
            reward: None,
            note: "reference method of Table 3",
        },
        PaperRow {
            method: "PPO, asymmetric impedance [15]",
            experiment: None,
            clearance_mm: 2.5,
            episodes_to_converge: None,
            steps: None,
            success: Some((0.79, 0.94)),
            reward: None,
            note: "reference method of Table 3",
        },
    ]
}
