//! The constants a sweep selects: the best, the best single stiffness, and their held-out
//! scores read back.

use super::table::SweepRow;
use crate::config::EVAL_EPISODES;
use crate::error::Error;
use crate::error::Result;
use crate::store::record::Table;
use std::path::Path;

/// The best row by mean reward (ties: higher success, then fewer steps, then the grid order).
pub fn best<'a>(rows: impl IntoIterator<Item = &'a SweepRow>) -> Option<&'a SweepRow> {
    let mut best: Option<&SweepRow> = None;
    for row in rows {
        let better = match best {
            None => true,
            Some(b) => {
                (row.mean_reward, row.success_rate, -row.mean_steps)
                    > (b.mean_reward, b.success_rate, -b.mean_steps)
            }
        };
        if better {
            best = Some(row);
        }
    }
    best
}

/// The best row with one stiffness on every axis (SARSA's kind of action), as [`best`].
pub fn best_uniform(rows: &[SweepRow]) -> Option<&SweepRow> {
    best(rows.iter().filter(|r| r.is_uniform()))
}

/// Read `held_out.csv` of the sweep whose `sweep.csv` rows are `rows`: two rows of
/// [`EVAL_EPISODES`] episodes, the constants [`best`] and [`best_uniform`] choose from
/// `rows`, in that order. Anything else is refused: a held-out score of another constant
/// than the selection's would be a baseline chosen on its own scoring episodes.
pub fn read_held_out(path: &Path, rows: &[SweepRow]) -> Result<[SweepRow; 2]> {
    let held = SweepRow::read(path)?;
    if let Some(row) = held.iter().find(|r| r.episodes != EVAL_EPISODES) {
        return Err(Error::format(
            path,
            format!(
                "{} episodes per constant: held-out scores are of {EVAL_EPISODES} episodes",
                row.episodes
            ),
        ));
    }
    let chosen = [best(rows).map(SweepRow::stiffness), best_uniform(rows).map(SweepRow::stiffness)];
    let found: Vec<Option<[f64; 3]>> = held.iter().map(|r| Some(r.stiffness())).collect();
    if found.as_slice() != chosen.as_slice() {
        return Err(Error::format(
            path,
            format!(
                "its constants {found:?} are not the best and the best single stiffness of \
                 sweep.csv, {chosen:?}, in that order"
            ),
        ));
    }
    let [a, b] = <[SweepRow; 2]>::try_from(held).expect("two rows, checked above");
    Ok([a, b])
}
