//! Mamdani fuzzy inference, shared by the fuzzy reward (`env::reward`, a layer above,
//! paper §2.2.2) and the fuzzy stiffness controller ([`crate::fuzzy::controller`], paper §3.3).
//!
//! The inference is the textbook Mamdani one: crisp inputs are clamped to their variable's
//! range, a rule fires with the minimum of its antecedent memberships (AND = min), each
//! rule clips its output set at its firing strength (implication = min), the clipped sets
//! are combined with max (aggregation), and the crisp output is the area centroid of the
//! aggregated curve. Because every membership function is piecewise linear, so is the
//! aggregated curve; the centroid is integrated exactly between its breakpoints (set
//! vertices, the points where a set crosses its clip level, and the crossings between
//! different clipped sets) instead of being sampled, so the output is continuous in the
//! inputs and free of discretisation steps that a learner could exploit.
//!
//! A rule table that is merely non-decreasing in an input does not make the output
//! non-decreasing: with max aggregation, two neighbouring rules that share a conclusion
//! let that set's clip level stay up while the inputs move, and the centroid can dip.
//! The default reward and controller therefore use tables that change by one output set
//! per input set, with narrow symmetric output sets (see their modules).
//!
//! # File format
//!
//! A system is a TOML table with `inputs` (an array of variables, in the order the crisp
//! inputs are passed to [`MamdaniSystem::infer`]), one `output` variable, `rules`, and an
//! optional `default`. A variable has a `name`, a `range = [lo, hi]` and its `sets`, each
//! a `name`, a `shape` (`"triangle"` or `"trapezoid"`) and its `points`:
//!
//! - `shape = "triangle"`, `points = [a, b, c]`: 0 at `a`, 1 at the apex `b`, 0 at `c`;
//! - `shape = "trapezoid"`, `points = [a, b, c, d]`: rises from `a` to `b`, 1 on
//!   `[b, c]`, falls to 0 at `d`.
//!
//! Points (integers are read as numbers too) must be non-decreasing and inside the range. `a == b` (or `b == c` for a
//! triangle's right side, `c == d` for a trapezoid) makes a vertical edge, which is how a
//! "shoulder" set that stays at 1 up to the end of the range is written, e.g.
//! `[0.0, 0.0, 5.0]` is 1 at 0 and falls to 0 at 5. Every value of an input's range must
//! belong to at least one set, so that some rule can always match.
//!
//! A system of two inputs writes its complete rule base as a matrix, the table `rules`
//! with one row per set of the first input, keyed by the set's name, each row listing the
//! output set for every set of the second input, in the order of those sets:
//!
//! ```text
//! [rules]   # rows: sets of `depth`; columns: `force` = low, high
//! shallow = ["stiff", "medium"]
//! deep = ["medium", "soft"]
//! ```
//!
//! A row of the wrong length, a row missing or named after no set of the first input is
//! an error when the file is read; an entry naming no output set fails validation, which
//! names it as `rules.<row>[<column>]`. Rows are matched by name, so an overlay file can
//! replace one row alone.
//!
//! Any other rule base (one input, three, or rules that leave combinations out) is an
//! array `[[rules]]` of `{ if = ["variable is SET", ...], then = "SET" }`: the antecedents
//! (joined by AND) name input variables and their sets, `then` names a set of the output.
//! `default` is the output returned when no rule fires at all; without it the midpoint of
//! the output range is returned. With a complete rule base (every combination of input
//! sets has a rule) and covered input ranges that never happens.
//!
//! ```toml
//! # default = 0.5          # optional: output when no rule fires
//!
//! [[inputs]]
//! name = "depth"
//! range = [0.0, 35.0]
//! sets = [
//!     { name = "shallow", shape = "trapezoid", points = [0.0, 0.0, 10.0, 25.0] },
//!     { name = "deep", shape = "trapezoid", points = [10.0, 25.0, 35.0, 35.0] },
//! ]
//!
//! [output]
//! name = "stiffness"
//! range = [0.1, 4.0]
//! sets = [
//!     { name = "soft", shape = "triangle", points = [0.1, 0.1, 2.0] },
//!     { name = "stiff", shape = "triangle", points = [2.0, 4.0, 4.0] },
//! ]
//!
//! [[rules]]
//! if = ["depth is shallow"]
//! then = "stiff"
//!
//! [[rules]]
//! if = ["depth is deep"]
//! then = "soft"
//! ```

mod infer;
mod validate;

use serde::{Deserialize, Serialize};
use std::fmt;

/// A piecewise-linear membership function over one variable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MembershipFunction {
    /// 0 at `a`, rising to 1 at `b`, falling to 0 at `c`.
    Triangle {
        /// Left foot.
        a: f64,
        /// Apex.
        b: f64,
        /// Right foot.
        c: f64,
    },
    /// 0 at `a`, rising to 1 at `b`, 1 up to `c`, falling to 0 at `d`.
    Trapezoid {
        /// Left foot.
        a: f64,
        /// Start of the plateau.
        b: f64,
        /// End of the plateau.
        c: f64,
        /// Right foot.
        d: f64,
    },
}

impl MembershipFunction {
    /// The function as a trapezoid `[a, b, c, d]` (a triangle has `b == c`).
    pub fn corners(&self) -> [f64; 4] {
        match *self {
            MembershipFunction::Triangle { a, b, c } => [a, b, b, c],
            MembershipFunction::Trapezoid { a, b, c, d } => [a, b, c, d],
        }
    }

    /// The points as written in a file: three for a triangle, four for a trapezoid.
    pub fn points(&self) -> Vec<f64> {
        match *self {
            MembershipFunction::Triangle { a, b, c } => vec![a, b, c],
            MembershipFunction::Trapezoid { a, b, c, d } => vec![a, b, c, d],
        }
    }

    /// The shape's name as written in a file.
    pub fn shape(&self) -> Shape {
        match self {
            MembershipFunction::Triangle { .. } => Shape::Triangle,
            MembershipFunction::Trapezoid { .. } => Shape::Trapezoid,
        }
    }

    /// Degree of membership of `x`, in [0, 1] (NaN for a NaN `x`).
    ///
    /// A vertical edge (`a == b` or `c == d`) belongs to the plateau, so a shoulder set
    /// is 1 exactly at the end of the range.
    pub fn membership(&self, x: f64) -> f64 {
        if x.is_nan() {
            return f64::NAN;
        }
        let [a, b, c, d] = self.corners();
        if x < a || x > d {
            0.0
        } else if x < b {
            (x - a) / (b - a)
        } else if x <= c {
            1.0
        } else {
            (d - x) / (d - c)
        }
    }

    /// Builds a function from a shape and its points, or says why they do not fit.
    pub fn from_points(shape: Shape, points: &[f64]) -> std::result::Result<Self, String> {
        match (shape, points) {
            (Shape::Triangle, &[a, b, c]) => Ok(MembershipFunction::Triangle { a, b, c }),
            (Shape::Trapezoid, &[a, b, c, d]) => Ok(MembershipFunction::Trapezoid { a, b, c, d }),
            (Shape::Triangle, _) => {
                Err(format!("a triangle needs 3 points [a, b, c], got {}", points.len()))
            }
            (Shape::Trapezoid, _) => {
                Err(format!("a trapezoid needs 4 points [a, b, c, d], got {}", points.len()))
            }
        }
    }
}

/// The shape of a membership function, as named in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// `points = [a, b, c]`.
    Triangle,
    /// `points = [a, b, c, d]`.
    Trapezoid,
}

/// A named fuzzy set of a variable: `{ name = "VB", shape = "triangle", points = [..] }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SetFile", into = "SetFile")]
pub struct FuzzySet {
    /// The set's name, used by the rules (no spaces).
    pub name: String,
    /// Its membership function.
    pub membership: MembershipFunction,
}

impl FuzzySet {
    /// A triangular set.
    pub fn triangle(name: &str, a: f64, b: f64, c: f64) -> Self {
        FuzzySet { name: name.to_string(), membership: MembershipFunction::Triangle { a, b, c } }
    }

    /// A trapezoidal set.
    pub fn trapezoid(name: &str, a: f64, b: f64, c: f64, d: f64) -> Self {
        FuzzySet {
            name: name.to_string(),
            membership: MembershipFunction::Trapezoid { a, b, c, d },
        }
    }
}

/// How a [`FuzzySet`] is written: flat, so that a set fits on one line of TOML.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SetFile {
    name: String,
    shape: Shape,
    points: Vec<f64>,
}

impl TryFrom<SetFile> for FuzzySet {
    type Error = String;

    fn try_from(file: SetFile) -> std::result::Result<Self, String> {
        let membership = MembershipFunction::from_points(file.shape, &file.points)
            .map_err(|message| format!("set `{}`: {message}", file.name))?;
        Ok(FuzzySet { name: file.name, membership })
    }
}

impl From<FuzzySet> for SetFile {
    fn from(set: FuzzySet) -> Self {
        SetFile { shape: set.membership.shape(), points: set.membership.points(), name: set.name }
    }
}

/// A linguistic variable: a name, a range of crisp values and its sets (order preserved).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuzzyVariable {
    /// The name the rules use (no spaces).
    pub name: String,
    /// `[lo, hi]`: crisp inputs are clamped to it; the output centroid lies in it.
    #[serde(deserialize_with = "crate::error::arrays::range")]
    pub range: [f64; 2],
    /// The variable's fuzzy sets.
    pub sets: Vec<FuzzySet>,
}

impl FuzzyVariable {
    /// Position of the set called `name`.
    pub(crate) fn set_index(&self, name: &str) -> Option<usize> {
        self.sets.iter().position(|set| set.name == name)
    }

    /// `x` clamped to the range (NaN stays NaN).
    pub fn clamp(&self, x: f64) -> f64 {
        // Not `f64::clamp`, which panics on a reversed range (an unvalidated file), and
        // not a bare `max`/`min`, which would turn NaN into the lower bound.
        if x.is_nan() { x } else { x.max(self.range[0]).min(self.range[1]) }
    }
}

/// One antecedent of a rule, `"variable is SET"`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Condition {
    /// Name of an input variable.
    pub variable: String,
    /// Name of one of its sets.
    pub set: String,
}

impl Condition {
    /// `variable is set`.
    pub fn new(variable: &str, set: &str) -> Self {
        Condition { variable: variable.to_string(), set: set.to_string() }
    }
}

impl std::str::FromStr for Condition {
    type Err = String;

    fn from_str(text: &str) -> std::result::Result<Self, String> {
        match text.split_whitespace().collect::<Vec<_>>().as_slice() {
            [variable, "is", set] => Ok(Condition::new(variable, set)),
            _ => Err(format!("a condition reads \"variable is SET\", got \"{text}\"")),
        }
    }
}

impl TryFrom<String> for Condition {
    type Error = String;

    fn try_from(text: String) -> std::result::Result<Self, String> {
        text.parse()
    }
}

impl From<Condition> for String {
    fn from(condition: Condition) -> Self {
        condition.to_string()
    }
}

impl fmt::Display for Condition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} is {}", self.variable, self.set)
    }
}

/// `if` all conditions hold (AND = min) `then` the output is the named set.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rule {
    /// The antecedents, e.g. `["depth is VB", "force is G"]`.
    #[serde(rename = "if")]
    pub conditions: Vec<Condition>,
    /// Name of a set of the output variable.
    pub then: String,
}

impl Rule {
    /// A rule from `(variable, set)` pairs and an output set.
    pub fn new(conditions: &[(&str, &str)], then: &str) -> Self {
        Rule {
            conditions: conditions.iter().map(|(v, s)| Condition::new(v, s)).collect(),
            then: then.to_string(),
        }
    }
}

/// A Mamdani fuzzy inference system: min AND, min implication, max aggregation, exact
/// area-centroid defuzzification.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SystemFile", into = "SystemFile")]
pub struct MamdaniSystem {
    /// Output when no rule fires; the midpoint of the output range when absent.
    pub default: Option<f64>,
    /// Input variables, in the order [`MamdaniSystem::infer`] takes the crisp values.
    pub inputs: Vec<FuzzyVariable>,
    /// The output variable.
    pub output: FuzzyVariable,
    /// The rule base.
    pub rules: Vec<Rule>,
}

/// How a [`MamdaniSystem`] is written: its rules as a matrix when they form one.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SystemFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    default: Option<f64>,
    inputs: Vec<FuzzyVariable>,
    output: FuzzyVariable,
    rules: RulesFile,
}

/// The two written forms of a rule base.
enum RulesFile {
    /// `[[rules]]`: any rule base.
    List(Vec<Rule>),
    /// `[rules]`: `row = [output set per column]`, rows keyed by the first input's sets
    /// and in their order when written.
    Matrix(Vec<(String, Vec<String>)>),
}

impl Serialize for RulesFile {
    fn serialize<S: serde::Serializer>(
        &self,
        serializer: S,
    ) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        match self {
            RulesFile::List(rules) => rules.serialize(serializer),
            RulesFile::Matrix(rows) => {
                let mut map = serializer.serialize_map(Some(rows.len()))?;
                for (row, cells) in rows {
                    map.serialize_entry(row, cells)?;
                }
                map.end()
            }
        }
    }
}

impl<'de> Deserialize<'de> for RulesFile {
    fn deserialize<D: serde::Deserializer<'de>>(
        deserializer: D,
    ) -> std::result::Result<Self, D::Error> {
        struct Form;
        impl<'de> serde::de::Visitor<'de> for Form {
            type Value = RulesFile;

            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(
                    "a rule matrix (a table: first-input set = [output set per second-input set]) \
                     or an array of rules { if = [...], then = \"SET\" }",
                )
            }

            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<RulesFile, A::Error> {
                let mut rules = Vec::new();
                while let Some(rule) = seq.next_element::<Rule>()? {
                    rules.push(rule);
                }
                Ok(RulesFile::List(rules))
            }

            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> std::result::Result<RulesFile, A::Error> {
                let mut rows = Vec::new();
                while let Some(row) = map.next_entry::<String, Vec<String>>()? {
                    rows.push(row);
                }
                Ok(RulesFile::Matrix(rows))
            }
        }
        deserializer.deserialize_any(Form)
    }
}

impl TryFrom<SystemFile> for MamdaniSystem {
    type Error = String;

    fn try_from(file: SystemFile) -> std::result::Result<Self, String> {
        let rules = match file.rules {
            RulesFile::List(rules) => rules,
            RulesFile::Matrix(rows) => matrix_rules(&file.inputs, rows)?,
        };
        Ok(MamdaniSystem { default: file.default, inputs: file.inputs, output: file.output, rules })
    }
}

impl From<MamdaniSystem> for SystemFile {
    fn from(system: MamdaniSystem) -> Self {
        let rules = match system.matrix() {
            Some(rows) => RulesFile::Matrix(
                rows.into_iter()
                    .map(|(row, cells)| {
                        (row.to_string(), cells.into_iter().map(str::to_string).collect())
                    })
                    .collect(),
            ),
            None => RulesFile::List(system.rules),
        };
        SystemFile { default: system.default, inputs: system.inputs, output: system.output, rules }
    }
}

/// The rules of a rule matrix, in the order of the first input's sets, then the second's.
fn matrix_rules(
    inputs: &[FuzzyVariable],
    rows: Vec<(String, Vec<String>)>,
) -> std::result::Result<Vec<Rule>, String> {
    let [first, second] = inputs else {
        return Err(format!(
            "rules: a rule matrix needs exactly two inputs, this system has {}; \
             write the rules as [[rules]] blocks instead",
            inputs.len()
        ));
    };
    fn names(v: &FuzzyVariable) -> Vec<&str> {
        v.sets.iter().map(|s| s.name.as_str()).collect()
    }
    let mut by_set: Vec<Option<Vec<String>>> = vec![None; first.sets.len()];
    for (row, cells) in rows {
        let Some(i) = first.set_index(&row) else {
            return Err(format!(
                "rules.{row}: `{row}` is not a set of input `{}`; the rows are its sets {:?}",
                first.name,
                names(first)
            ));
        };
        if cells.len() != second.sets.len() {
            return Err(format!(
                "rules.{row}: {} entries, but a row holds one output set per set of input \
                 `{}` ({} sets: {:?})",
                cells.len(),
                second.name,
                second.sets.len(),
                names(second)
            ));
        }
        by_set[i] = Some(cells);
    }
    let mut rules = Vec::with_capacity(first.sets.len() * second.sets.len());
    for (set, row) in first.sets.iter().zip(by_set) {
        let Some(cells) = row else {
            return Err(format!(
                "rules: no row for set `{}` of input `{}`; a rule matrix has one row per set {:?}",
                set.name,
                first.name,
                names(first)
            ));
        };
        for (column, then) in second.sets.iter().zip(cells) {
            rules.push(Rule::new(&[(&first.name, &set.name), (&second.name, &column.name)], &then));
        }
    }
    Ok(rules)
}

impl MamdaniSystem {
    /// The rule base as a matrix, `(first-input set, output set per second-input set)` in
    /// the order of the sets, when it is one: two inputs and exactly one rule per pair of
    /// their sets, in that order.
    fn matrix(&self) -> Option<Vec<(&str, Vec<&str>)>> {
        let [first, second] = self.inputs.as_slice() else { return None };
        let columns = second.sets.len();
        if columns == 0 || self.rules.len() != first.sets.len() * columns {
            return None;
        }
        let mut rows = Vec::with_capacity(first.sets.len());
        for (set, rules) in first.sets.iter().zip(self.rules.chunks(columns)) {
            let in_place = rules.iter().zip(&second.sets).all(|(rule, column)| {
                rule.conditions
                    == [
                        Condition::new(&first.name, &set.name),
                        Condition::new(&second.name, &column.name),
                    ]
            });
            if !in_place {
                return None;
            }
            rows.push((set.name.as_str(), rules.iter().map(|r| r.then.as_str()).collect()));
        }
        Some(rows)
    }
}

/// `n + 1` evenly spaced points from `lo` to `hi`: where the tests of fuzzy systems (the
/// reward, the fuzzy controller) probe their monotonicity and ranges.
#[cfg(test)]
pub(crate) fn grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> + Clone {
    (0..=n).map(move |k| lo + (hi - lo) * k as f64 / n as f64)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::seeding::{self, Stream};
    use rand::RngExt;

    pub(super) fn two_rule_system() -> MamdaniSystem {
        MamdaniSystem {
            default: None,
            inputs: vec![
                FuzzyVariable {
                    name: "x".into(),
                    range: [0.0, 10.0],
                    sets: vec![
                        FuzzySet::triangle("low", 0.0, 0.0, 10.0),
                        FuzzySet::triangle("high", 0.0, 10.0, 10.0),
                    ],
                },
                FuzzyVariable {
                    name: "z".into(),
                    range: [0.0, 10.0],
                    sets: vec![
                        FuzzySet::triangle("near", 0.0, 0.0, 10.0),
                        FuzzySet::triangle("far", 0.0, 10.0, 10.0),
                    ],
                },
            ],
            output: FuzzyVariable {
                name: "y".into(),
                range: [0.0, 12.0],
                sets: vec![
                    FuzzySet::triangle("A", 0.0, 4.0, 8.0),
                    FuzzySet::triangle("B", 4.0, 8.0, 12.0),
                ],
            },
            rules: vec![
                Rule::new(&[("x", "low"), ("z", "near")], "A"),
                Rule::new(&[("x", "high")], "B"),
            ],
        }
    }

    /// x = 2.5, z = 2: low = 0.75, near = 0.8, high = 0.25, so rule 1 fires at
    /// min(0.75, 0.8) = 0.75 and rule 2 at 0.25. A = tri(0, 4, 8) clipped at 0.75 and
    /// B = tri(4, 8, 12) clipped at 0.25; their max is, piece by piece,
    ///   [0, 3]   y/4            area 9/8   moment ∫ y²/4        = 27/12
    ///   [3, 5]   3/4            area 3/2   moment 3/4 · 16/2    = 72/12
    ///   [5, 7]   (8 − y)/4      area 1     moment ∫ y(8 − y)/4  = 70/12
    ///   [7, 11]  1/4 (B's top)  area 1     moment 1/4 · 72/2    = 108/12
    ///   [11, 12] (12 − y)/4     area 1/8   moment ∫ y(12 − y)/4 = 17/12
    /// (A falls to B's clip level at y = 7, the crossing of two clipped sets.)
    /// Area 19/4, moment 294/12 = 49/2, centroid 98/19.
    #[test]
    fn two_rule_example_matches_hand_centroid() {
        let system = two_rule_system();
        system.validate("<test>", "").unwrap();
        let strengths = system.fire(&[2.5, 2.0]);
        assert!((strengths[0] - 0.75).abs() < 1e-15 && (strengths[1] - 0.25).abs() < 1e-15);
        let y = system.infer(&[2.5, 2.0]);
        assert!((y - 98.0 / 19.0).abs() < 1e-9, "centroid {y}");
    }

    #[test]
    fn inputs_are_clamped_to_their_range() {
        let system = two_rule_system();
        assert_eq!(system.fire(&[-3.0, 20.0]), system.fire(&[0.0, 10.0]));
        assert_eq!(system.infer(&[-3.0, 20.0]), system.infer(&[0.0, 10.0]));
        assert!(system.infer(&[f64::NAN, 1.0]).is_nan());
        let strengths = system.fire(&[f64::NAN, 1.0]);
        assert!(strengths[0].is_nan() && strengths[1].is_nan(), "{strengths:?}");
    }

    #[test]
    fn nothing_fired_gives_the_fallback() {
        let mut system = two_rule_system();
        // Only "x is low AND z is far" remains; at z = 0, far = 0.
        system.rules = vec![Rule::new(&[("x", "low"), ("z", "far")], "A")];
        assert_eq!(system.infer(&[1.0, 0.0]), 6.0);
        system.default = Some(1.5);
        assert_eq!(system.infer(&[1.0, 0.0]), 1.5);
        assert!((system.infer(&[0.0, 10.0]) - 4.0).abs() < 1e-12);
    }

    fn random_variable(rng: &mut seeding::Rng, name: &str, lo: f64, hi: f64) -> FuzzyVariable {
        let count = rng.random_range(2..=5);
        let sets = (0..count)
            .map(|j| {
                let mut points: Vec<f64> =
                    (0..4).map(|_| rng.random_range(lo..hi)).collect::<Vec<_>>();
                points.sort_by(f64::total_cmp);
                let name = format!("s{j}");
                // Some shoulders and triangles, so vertical edges and apexes occur.
                match rng.random_range(0..4) {
                    0 => FuzzySet::triangle(&name, points[0], points[1], points[3]),
                    1 => FuzzySet::trapezoid(&name, lo, lo, points[1], points[2]),
                    2 => FuzzySet::trapezoid(&name, points[1], points[2], hi, hi),
                    _ => FuzzySet::trapezoid(&name, points[0], points[1], points[2], points[3]),
                }
            })
            .collect();
        FuzzyVariable { name: name.into(), range: [lo, hi], sets }
    }

    /// The aggregated curve, evaluated directly from the definition.
    fn aggregated(system: &MamdaniSystem, strengths: &[f64], y: f64) -> f64 {
        system
            .rules
            .iter()
            .zip(strengths)
            .map(|(rule, &s)| {
                let j = system.output.set_index(&rule.then).unwrap();
                system.output.sets[j].membership.membership(y).min(s)
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn exact_centroid_matches_fine_riemann_sum_on_random_systems() {
        let mut checked = 0;
        for index in 0..40 {
            let mut rng = seeding::rng(2022, Stream::Exploration, index);
            let lo = rng.random_range(-5.0..5.0);
            let hi = lo + rng.random_range(0.5..20.0);
            let system = MamdaniSystem {
                default: None,
                inputs: vec![
                    random_variable(&mut rng, "u", 0.0, 1.0),
                    random_variable(&mut rng, "v", -2.0, 3.0),
                ],
                output: random_variable(&mut rng, "y", lo, hi),
                rules: (0..rng.random_range(2..8))
                    .map(|_| {
                        let u = format!("s{}", rng.random_range(0..2));
                        let v = format!("s{}", rng.random_range(0..2));
                        let then = format!("s{}", rng.random_range(0..2));
                        Rule::new(&[("u", &u), ("v", &v)], &then)
                    })
                    .collect(),
            };
            let inputs = [rng.random_range(0.0..1.0), rng.random_range(-2.0..3.0)];
            let strengths = system.fire(&inputs);
            let n = 400_000;
            let dy = (hi - lo) / n as f64;
            let (mut area, mut moment) = (0.0, 0.0);
            for k in 0..n {
                let y = lo + (k as f64 + 0.5) * dy;
                let mu = aggregated(&system, &strengths, y);
                area += mu * dy;
                moment += mu * y * dy;
            }
            let exact = system.infer(&inputs);
            if area < 1e-3 {
                continue;
            }
            checked += 1;
            let sampled = moment / area;
            assert!(
                (exact - sampled).abs() < 1e-6 * (hi - lo).max(1.0),
                "system {index}: exact {exact}, sampled {sampled}, strengths {strengths:?}"
            );
        }
        assert!(checked >= 20, "only {checked} random systems fired");
    }

    /// The example in this module's documentation is a valid system.
    #[test]
    fn module_doc_example_parses_and_validates() {
        let source = include_str!("mod.rs");
        let example: String = source
            .lines()
            .skip_while(|line| *line != "//! ```toml")
            .skip(1)
            .take_while(|line| *line != "//! ```")
            .map(|line| line.strip_prefix("//!").unwrap_or(line).trim_start_matches(' '))
            .collect::<Vec<_>>()
            .join("\n");
        let system: MamdaniSystem = toml::from_str(&example).unwrap();
        system.validate("<doc>", "").unwrap();
        assert!(system.infer(&[2.0]) > system.infer(&[30.0]));
    }

    /// Two inputs: the rules are written as a matrix, read back alike, and the matrix is
    /// refused where it has no meaning.
    #[test]
    fn two_input_rules_are_a_matrix() {
        let variable = |name: &str| FuzzyVariable {
            name: name.into(),
            range: [0.0, 1.0],
            sets: vec![
                FuzzySet::triangle("lo", 0.0, 0.0, 1.0),
                FuzzySet::triangle("hi", 0.0, 1.0, 1.0),
            ],
        };
        let mut system = MamdaniSystem {
            default: None,
            inputs: vec![variable("x"), variable("y")],
            output: variable("z"),
            rules: vec![
                Rule::new(&[("x", "lo"), ("y", "lo")], "lo"),
                Rule::new(&[("x", "lo"), ("y", "hi")], "hi"),
                Rule::new(&[("x", "hi"), ("y", "lo")], "hi"),
                Rule::new(&[("x", "hi"), ("y", "hi")], "hi"),
            ],
        };
        let text = toml::to_string(&system).unwrap();
        assert!(text.contains("[rules]\nlo = [\"lo\", \"hi\"]\nhi = [\"hi\", \"hi\"]\n"), "{text}");
        assert_eq!(toml::from_str::<MamdaniSystem>(&text).unwrap(), system);
        // Rows are matched by name, not by position.
        let swapped = text.replace(
            "lo = [\"lo\", \"hi\"]\nhi = [\"hi\", \"hi\"]",
            "hi = [\"hi\", \"hi\"]\nlo = [\"lo\", \"hi\"]",
        );
        assert_eq!(toml::from_str::<MamdaniSystem>(&swapped).unwrap(), system);
        let missing = text.replace("hi = [\"hi\", \"hi\"]\n", "");
        let e = toml::from_str::<MamdaniSystem>(&missing).unwrap_err().to_string();
        assert!(e.contains("no row for set `hi` of input `x`"), "{e}");
        // A rule base that is not a complete matrix in order stays a list of rules.
        system.rules.pop();
        let text = toml::to_string(&system).unwrap();
        assert!(text.contains("[[rules]]"), "{text}");
        assert_eq!(toml::from_str::<MamdaniSystem>(&text).unwrap(), system);
        let one_input = "[[inputs]]\nname = \"x\"\nrange = [0.0, 1.0]\n\
            sets = [{ name = \"lo\", shape = \"triangle\", points = [0.0, 0.0, 1.0] }]\n\
            [output]\nname = \"z\"\nrange = [0.0, 1.0]\n\
            sets = [{ name = \"lo\", shape = \"triangle\", points = [0.0, 0.0, 1.0] }]\n\
            [rules]\nlo = [\"lo\"]\n";
        let e = toml::from_str::<MamdaniSystem>(one_input).unwrap_err().to_string();
        assert!(e.contains("needs exactly two inputs"), "{e}");
    }

    #[test]
    fn toml_form_reads_and_round_trips() {
        let text = r#"
            [[inputs]]
            name = "x"
            range = [0.0, 10.0]
            sets = [
                { name = "low", shape = "triangle", points = [0.0, 0.0, 10.0] },
                { name = "high", shape = "trapezoid", points = [0.0, 10.0, 10.0, 10.0] },
            ]

            [output]
            name = "y"
            range = [0, 12]
            sets = [
                { name = "A", shape = "triangle", points = [0, 4, 8] },
                { name = "B", shape = "triangle", points = [4, 8, 12] },
            ]

            [[rules]]
            if = ["x is low"]
            then = "A"

            [[rules]]
            if = ["x   is high"]
            then = "B"
        "#;
        let system: MamdaniSystem = toml::from_str(text).unwrap();
        system.validate("<test>", "").unwrap();
        assert_eq!(system.rules[1].conditions[0], Condition::new("x", "high"));
        assert_eq!(system.inputs[0].sets[1].membership.corners(), [0.0, 10.0, 10.0, 10.0]);
        let written = toml::to_string(&system).unwrap();
        let back: MamdaniSystem = toml::from_str(&written).unwrap();
        assert_eq!(back, system);

        let bad_points = text.replace("[0, 4, 8]", "[0, 4]");
        let err = toml::from_str::<MamdaniSystem>(&bad_points).unwrap_err().to_string();
        assert!(err.contains("set `A`: a triangle needs 3 points"), "{err}");
        let bad_rule = text.replace("x is low", "x low");
        let err = toml::from_str::<MamdaniSystem>(&bad_rule).unwrap_err().to_string();
        assert!(err.contains("variable is SET"), "{err}");
        let unknown = text.replace("name = \"low\",", "name = \"low\", colour = 1,");
        assert!(toml::from_str::<MamdaniSystem>(&unknown).is_err());
    }
}
