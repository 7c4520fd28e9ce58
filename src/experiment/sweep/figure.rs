//! The heat map of a sweep (`sweep.png`, `sweep.svg`).

use super::choice::{best, best_uniform};
use super::table::{SweepRow, grid_of};
use crate::draw::HeatCell;
use crate::draw::HeatMap;
use crate::draw::HeatPanel;
use crate::draw::Outline;

/// The heat map of the sweep: mean reward over K1 (columns) × K3 (rows), a panel per K2,
/// each cell's mean reward and success rate written in it. The two constants the sweep
/// selects are outlined, the best constant in black and the best single stiffness in red
/// (both when they are one): the baseline Table 3 and `check` score on the held-out
/// starts. An outline of the cells that fail in some episodes would mark nearly every cell
/// of a sweep, and tell a reader nothing the success rate in the cell does not.
pub fn heat_map(rows: &[SweepRow]) -> HeatMap {
    let grid = grid_of(rows);
    let find =
        |k1: f64, k2: f64, k3: f64| rows.iter().find(|r| r.k1 == k1 && r.k2 == k2 && r.k3 == k3);
    let chosen = |r: Option<&SweepRow>| r.map(SweepRow::stiffness);
    let (best, uniform) = (chosen(best(rows)), chosen(best_uniform(rows)));
    let ticks: Vec<String> = grid.iter().map(|k| format!("{k}")).collect();
    let panels = grid
        .iter()
        .map(|&k2| HeatPanel {
            caption: format!("K2 (z) = {k2} N/mm"),
            cells: grid
                .iter()
                .map(|&k3| {
                    grid.iter()
                        .map(|&k1| match find(k1, k2, k3) {
                            Some(r) => HeatCell {
                                value: r.mean_reward,
                                label: format!(
                                    "{:.2}\n{:.0} %",
                                    r.mean_reward,
                                    100.0 * r.success_rate
                                ),
                                outline: match (
                                    best == Some(r.stiffness()),
                                    uniform == Some(r.stiffness()),
                                ) {
                                    (true, true) => Outline::Both,
                                    (true, false) => Outline::Primary,
                                    (false, true) => Outline::Secondary,
                                    (false, false) => Outline::None,
                                },
                            },
                            None => HeatCell {
                                value: f64::NAN,
                                label: String::new(),
                                outline: Outline::None,
                            },
                        })
                        .collect()
                })
                .collect(),
        })
        .collect();
    HeatMap {
        title: "Constant stiffness sweep: mean reward (and success) on the selection starts"
            .to_string(),
        x_label: "K1 (x, y), N/mm".to_string(),
        x_ticks: ticks.clone(),
        y_label: "K3 (rotation), N·m/rad".to_string(),
        y_ticks: ticks,
        panels,
        scale_label: "mean reward".to_string(),
        outline_legend: "black outline: the best constant; red outline: the best single \
                         stiffness (chosen here, scored on the held-out starts: held_out.csv)"
            .to_string(),
    }
}
