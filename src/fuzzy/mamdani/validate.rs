//! The checks of a fuzzy system and its variables: names, ranges, points, the cover of
//! every input range, and rules that name what exists.

use crate::error::{Error, Result};
use crate::fuzzy::mamdani::{FuzzySet, FuzzyVariable, MamdaniSystem, Rule};

impl FuzzyVariable {
    fn validate(&self, file: &str, field: &str, require_cover: bool) -> Result<()> {
        check_name(file, &format!("{field}.name"), &self.name)?;
        let [lo, hi] = self.range;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(Error::config(
                file,
                format!("{field}.range"),
                format!("must be [lo, hi] with finite lo < hi, got [{lo}, {hi}]"),
            ));
        }
        if self.sets.is_empty() {
            return Err(Error::config(
                file,
                format!("{field}.sets"),
                format!("variable `{}` needs at least one set", self.name),
            ));
        }
        for (j, set) in self.sets.iter().enumerate() {
            let set_field = format!("{field}.sets[{j}]");
            check_name(file, &format!("{set_field}.name"), &set.name)?;
            if self.sets[..j].iter().any(|other| other.name == set.name) {
                return Err(Error::config(
                    file,
                    format!("{set_field}.name"),
                    format!("set `{}` appears twice in variable `{}`", set.name, self.name),
                ));
            }
            let points = set.membership.points();
            let points_field = format!("{set_field}.points");
            if points.iter().any(|p| !p.is_finite()) {
                return Err(Error::config(
                    file,
                    points_field,
                    format!("set `{}`: points must be finite, got {points:?}", set.name),
                ));
            }
            if points.windows(2).any(|w| w[0] > w[1]) {
                return Err(Error::config(
                    file,
                    points_field,
                    format!("set `{}`: points must be non-decreasing, got {points:?}", set.name),
                ));
            }
            if points[0] < lo || points[points.len() - 1] > hi {
                return Err(Error::config(
                    file,
                    points_field,
                    format!(
                        "set `{}`: points must be in the range [{lo}, {hi}], got {points:?}",
                        set.name
                    ),
                ));
            }
            if points[0] == points[points.len() - 1] {
                return Err(Error::config(
                    file,
                    points_field,
                    format!("set `{}`: first and last point must differ, got {points:?}", set.name),
                ));
            }
        }
        if require_cover && let Some(gap) = first_uncovered(&self.sets, lo, hi) {
            return Err(Error::config(
                file,
                format!("{field}.sets"),
                format!(
                    "no set of variable `{}` covers {gap}: every value of the range [{lo}, {hi}] \
                     must have a membership above 0 in some set, or no rule can fire there",
                    self.name
                ),
            ));
        }
        Ok(())
    }
}

/// The first point of `[lo, hi]` where every set's membership is 0, if any.
///
/// Each set is positive on the open interval `(a, d)`, plus `a` itself when `a == b` and
/// `d` itself when `c == d`; the sweep walks those intervals in order of their left end.
fn first_uncovered(sets: &[FuzzySet], lo: f64, hi: f64) -> Option<f64> {
    let mut intervals: Vec<(f64, bool, f64, bool)> = sets
        .iter()
        .map(|set| {
            let [a, b, c, d] = set.membership.corners();
            (a, a == b, d, c == d)
        })
        .collect();
    // Closed left ends first on ties, so that a shoulder can cover the point another set
    // only approaches.
    intervals.sort_by(|x, y| x.0.total_cmp(&y.0).then(y.1.cmp(&x.1)));
    // [lo, reach] (closed) or [lo, reach) (open) is covered so far.
    let mut reach = lo;
    let mut closed = false;
    for (a, left_closed, d, right_closed) in intervals {
        if reach > hi || (reach == hi && closed) {
            break;
        }
        let connects = a < reach || (a == reach && (closed || left_closed));
        if !connects {
            return Some(reach);
        }
        if d > reach {
            reach = d;
            closed = right_closed;
        } else if d == reach {
            closed |= right_closed;
        }
    }
    if reach > hi || (reach == hi && closed) { None } else { Some(reach) }
}

fn check_name(file: &str, field: &str, name: &str) -> Result<()> {
    if name.is_empty() || name.chars().any(char::is_whitespace) {
        return Err(Error::config(
            file,
            field,
            format!("must be a non-empty name without spaces, got `{name}`"),
        ));
    }
    Ok(())
}

impl MamdaniSystem {
    /// Checks names, ranges, points and rules; `field_prefix` (e.g. `reward.process`)
    /// starts every field name in the error.
    pub fn validate(&self, file: &str, field_prefix: &str) -> Result<()> {
        let field = |rest: &str| {
            if field_prefix.is_empty() {
                rest.to_string()
            } else {
                format!("{field_prefix}.{rest}")
            }
        };
        if self.inputs.is_empty() {
            return Err(Error::config(file, field("inputs"), "needs at least one input variable"));
        }
        for (i, input) in self.inputs.iter().enumerate() {
            input.validate(file, &field(&format!("inputs[{i}]")), true)?;
            if self.inputs[..i].iter().any(|other| other.name == input.name) {
                return Err(Error::config(
                    file,
                    field(&format!("inputs[{i}].name")),
                    format!("input `{}` appears twice", input.name),
                ));
            }
        }
        self.output.validate(file, &field("output"), false)?;
        let [lo, hi] = self.output.range;
        if let Some(default) = self.default
            && !(lo..=hi).contains(&default)
        {
            return Err(Error::config(
                file,
                field("default"),
                format!("must be in the output range [{lo}, {hi}], got {default}"),
            ));
        }
        if self.rules.is_empty() {
            return Err(Error::config(file, field("rules"), "needs at least one rule"));
        }
        let matrix = self.matrix();
        for (r, rule) in self.rules.iter().enumerate() {
            self.validate_rule(file, &field, r, rule, matrix.as_deref())?;
        }
        Ok(())
    }

    /// The checks of rule `r`: conditions on inputs and sets that exist, each input tested
    /// once, an output set that exists; `matrix` is the rule base as a matrix, to name a
    /// cell as it is written.
    fn validate_rule(
        &self,
        file: &str,
        field: &dyn Fn(&str) -> String,
        r: usize,
        rule: &Rule,
        matrix: Option<&[(&str, Vec<&str>)]>,
    ) -> Result<()> {
        if rule.conditions.is_empty() {
            return Err(Error::config(
                file,
                field(&format!("rules[{r}].if")),
                "needs at least one condition \"variable is SET\"",
            ));
        }
        for (k, condition) in rule.conditions.iter().enumerate() {
            let condition_field = field(&format!("rules[{r}].if[{k}]"));
            let Some(input) = self.inputs.iter().find(|v| v.name == condition.variable) else {
                let names: Vec<&str> = self.inputs.iter().map(|v| v.name.as_str()).collect();
                return Err(Error::config(
                    file,
                    condition_field,
                    format!(
                        "\"{condition}\": no input called `{}`; inputs are {names:?}",
                        condition.variable
                    ),
                ));
            };
            if input.set_index(&condition.set).is_none() {
                let names: Vec<&str> = input.sets.iter().map(|s| s.name.as_str()).collect();
                return Err(Error::config(
                    file,
                    condition_field,
                    format!(
                        "\"{condition}\": input `{}` has no set `{}`; its sets are {names:?}",
                        input.name, condition.set
                    ),
                ));
            }
            if rule.conditions[..k].iter().any(|c| c.variable == condition.variable) {
                return Err(Error::config(
                    file,
                    condition_field,
                    format!("\"{condition}\": input `{}` is tested twice", input.name),
                ));
            }
        }
        if self.output.set_index(&rule.then).is_none() {
            let names: Vec<&str> = self.output.sets.iter().map(|s| s.name.as_str()).collect();
            // Named as written: a cell of the matrix, or the `then` of a rule block.
            let then_field = match (matrix, self.inputs.get(1)) {
                (Some(rows), Some(second)) => {
                    let columns = second.sets.len();
                    format!("rules.{}[{}]", rows[r / columns].0, r % columns)
                }
                _ => format!("rules[{r}].then"),
            };
            return Err(Error::config(
                file,
                field(&then_field),
                format!(
                    "output `{}` has no set `{}`; its sets are {names:?}",
                    self.output.name, rule.then
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::mamdani::tests::two_rule_system;

    fn expect_field(system: &MamdaniSystem, field: &str) {
        match system.validate("test.toml", "p") {
            Err(Error::Config { file, field: got, .. }) => {
                assert_eq!(file, "test.toml");
                assert_eq!(got, field);
            }
            other => panic!("expected an error on {field}, got {other:?}"),
        }
    }

    #[test]
    fn validation_errors_name_the_field() {
        let good = two_rule_system();
        good.validate("test.toml", "p").unwrap();

        let mut s = good.clone();
        s.inputs[1].sets[0] = FuzzySet::triangle("near", 0.0, 5.0, 3.0);
        expect_field(&s, "p.inputs[1].sets[0].points");

        let mut s = good.clone();
        s.output.sets[1] = FuzzySet::triangle("B", 4.0, 8.0, 13.0);
        expect_field(&s, "p.output.sets[1].points");

        let mut s = good.clone();
        s.inputs[0].range = [10.0, 0.0];
        expect_field(&s, "p.inputs[0].range");

        let mut s = good.clone();
        s.inputs[0].sets[1].name = "low".into();
        expect_field(&s, "p.inputs[0].sets[1].name");

        let mut s = good.clone();
        s.rules[1] = Rule::new(&[("x", "medium")], "B");
        expect_field(&s, "p.rules[1].if[0]");

        let mut s = good.clone();
        s.rules[0] = Rule::new(&[("x", "low"), ("w", "near")], "A");
        expect_field(&s, "p.rules[0].if[1]");

        let mut s = good.clone();
        s.rules[0].then = "C".into();
        expect_field(&s, "p.rules[0].then");

        let mut s = good.clone();
        s.default = Some(13.0);
        expect_field(&s, "p.default");

        // A gap between the input sets: nothing would fire at x = 5.
        let mut s = good.clone();
        s.inputs[0].sets = vec![
            FuzzySet::triangle("low", 0.0, 0.0, 5.0),
            FuzzySet::triangle("high", 5.0, 10.0, 10.0),
        ];
        expect_field(&s, "p.inputs[0].sets");
        assert_eq!(first_uncovered(&s.inputs[0].sets, 0.0, 10.0), Some(5.0));
        // Without a shoulder the range end has membership 0 everywhere.
        s.inputs[0].sets = vec![FuzzySet::triangle("mid", 0.0, 5.0, 10.0)];
        assert_eq!(first_uncovered(&s.inputs[0].sets, 0.0, 10.0), Some(0.0));
        s.inputs[0].sets = vec![FuzzySet::trapezoid("all", 0.0, 0.0, 10.0, 10.0)];
        assert_eq!(first_uncovered(&s.inputs[0].sets, 0.0, 10.0), None);
    }
}
