//! The feature schema (docs/model.md#feature-schema): environment features, task families with ordered features,
//! per-feature domain, normalisation range, tolerance and margin weight, categorical encodings.
//! Families are data, not code.

use std::collections::{BTreeMap, HashSet};

use serde::{Deserialize, Serialize};

use crate::error::GraphError;

/// One named numeric (or categorical) feature of an environment or a task family.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Feature {
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// Domain: every value of this feature (query, class, upload, job target) lies in
    /// `[min, max]`; an exclusive end leaves the endpoint out (`min_exclusive`: `(min, …`).
    pub min: f64,
    pub max: f64,
    #[serde(default, skip_serializing_if = "is_false")]
    pub min_exclusive: bool,
    #[serde(default, skip_serializing_if = "is_false")]
    pub max_exclusive: bool,
    /// The range mapped onto [0, 1] for the encoders and the soft-sample margins (default: the
    /// domain). Declared, not fitted to the library, so no skill can stretch it (docs/decisions/README.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub norm: Option<[f64; 2]>,
    /// Half-width given to a bare class value when sampling, and slack of the blend span guard.
    pub tolerance: f64,
    /// Weight k_j of this feature in the soft-sample margin δ (docs/model.md#samples).
    pub margin_weight: f64,
    /// Categorical features: label → numeric code (paper: `fixed` = 1, `periodic` = 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub categories: Option<BTreeMap<String, f64>>,
}

fn is_false(b: &bool) -> bool {
    !*b
}

/// A number as people write it: `10`, not `10.0`.
/// A value as a message shows it: plain for everyday magnitudes, in exponent form for huge or
/// tiny ones (1e308 is not written out with 308 zeros).
fn num(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

impl Feature {
    /// A numeric feature with the closed domain `[min, max]` (normalised by it), no unit.
    pub fn numeric(name: &str, min: f64, max: f64, tolerance: f64, margin_weight: f64) -> Feature {
        Feature {
            name: name.into(),
            unit: None,
            min,
            max,
            min_exclusive: false,
            max_exclusive: false,
            norm: None,
            tolerance,
            margin_weight,
            categories: None,
        }
    }

    /// The domain written as an interval, e.g. `(0, 2]`.
    pub fn domain_text(&self) -> String {
        format!(
            "{}{}, {}{}",
            if self.min_exclusive { "(" } else { "[" },
            num(self.min),
            num(self.max),
            if self.max_exclusive { ")" } else { "]" }
        )
    }

    /// Whether `x` lies in the domain.
    pub fn in_domain(&self, x: f64) -> bool {
        let above = if self.min_exclusive {
            x > self.min
        } else {
            x >= self.min
        };
        let below = if self.max_exclusive {
            x < self.max
        } else {
            x <= self.max
        };
        x.is_finite() && above && below
    }

    /// `x` if it is a valid value of this feature: one of the declared codes of a categorical
    /// feature, a number within the domain otherwise; an error naming `field` if not.
    pub fn check(&self, x: f64, field: &str) -> Result<f64, GraphError> {
        if let Some(c) = &self.categories {
            if c.values().any(|&code| code == x) {
                return Ok(x);
            }
            let codes: Vec<String> = c
                .iter()
                .map(|(k, v)| format!("{k} = {}", num(*v)))
                .collect();
            return Err(GraphError::input(
                field,
                format!(
                    "{} is not a declared code (one of {})",
                    num(x),
                    codes.join(", ")
                ),
            ));
        }
        if self.in_domain(x) {
            Ok(x)
        } else {
            Err(GraphError::input(
                field,
                format!(
                    "{} is outside the domain {} of `{}`",
                    num(x),
                    self.domain_text(),
                    self.name
                ),
            ))
        }
    }

    /// The range mapped onto [0, 1]: the declared `norm`, or the domain.
    pub fn norm_range(&self) -> (f64, f64) {
        match self.norm {
            Some([lo, hi]) => (lo, hi),
            None => (self.min, self.max),
        }
    }

    /// The numeric value of a JSON value for this feature: a number or a category label, checked
    /// against the domain (categorical features: against the declared codes).
    pub fn value_of(&self, value: &serde_json::Value, field: &str) -> Result<f64, GraphError> {
        match value {
            serde_json::Value::Number(n) => {
                let x = n.as_f64().filter(|x| x.is_finite());
                let x = x.ok_or_else(|| GraphError::input(field, "must be a finite number"))?;
                self.check(x, field)
            }
            serde_json::Value::String(label) => self.code_of(label, field),
            _ => Err(GraphError::input(field, "must be a finite number")),
        }
    }

    /// The code of a category label, or the label parsed as a number, checked as [`Self::check`].
    pub fn code_of(&self, label: &str, field: &str) -> Result<f64, GraphError> {
        if let Some(code) = self.categories.as_ref().and_then(|c| c.get(label)) {
            return Ok(*code);
        }
        match label.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => self.check(x, field),
            _ => {
                let known = match &self.categories {
                    Some(c) => format!(
                        " (one of {})",
                        c.keys().cloned().collect::<Vec<_>>().join(", ")
                    ),
                    None => String::new(),
                };
                Err(GraphError::input(
                    field,
                    format!("`{label}` is not a finite number{known}"),
                ))
            }
        }
    }
}

/// A task family with its ordered feature list (the paper's positional vector order).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Family {
    pub name: String,
    pub features: Vec<Feature>,
}

/// The whole feature schema of a library.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Schema {
    pub environment: Vec<Feature>,
    pub families: Vec<Family>,
    /// Margin weight of a family mismatch between two task samples (ref: 15, docs/model.md#samples).
    pub family_margin_weight: f64,
}

/// Where each family's features sit in the task encoder input: family one-hot ⊕ the union of
/// all families' features by name (absent ones 0), docs/model.md#encoders.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskLayout {
    /// Union of feature names, in order of first appearance over the families.
    pub slots: Vec<String>,
    /// `family_slots[f][j]` = slot of feature j of family f.
    pub family_slots: Vec<Vec<usize>>,
}

impl TaskLayout {
    /// Encoder input width: one-hot families plus union slots.
    pub fn input_dim(&self) -> usize {
        self.family_slots.len() + self.slots.len()
    }
}

fn check_features(features: &[Feature], what: &str) -> Result<(), GraphError> {
    let mut seen = HashSet::new();
    if features.is_empty() {
        return Err(GraphError::input(what, "needs at least one feature"));
    }
    for f in features {
        let field = format!("{what}.{}", f.name);
        if f.name.trim().is_empty() {
            return Err(GraphError::input(what, "feature names must not be empty"));
        }
        if !seen.insert(f.name.as_str()) {
            return Err(GraphError::input(&field, "duplicate feature name"));
        }
        if !(f.tolerance.is_finite() && f.tolerance >= 0.0) {
            return Err(GraphError::input(
                &field,
                "tolerance must be a finite number ≥ 0",
            ));
        }
        if !(f.margin_weight.is_finite() && f.margin_weight >= 0.0) {
            return Err(GraphError::input(
                &field,
                "margin_weight must be a finite number ≥ 0",
            ));
        }
        if !(f.min.is_finite() && f.max.is_finite() && f.min <= f.max) {
            return Err(GraphError::input(
                &field,
                "the domain needs finite min ≤ max",
            ));
        }
        if f.min == f.max && (f.min_exclusive || f.max_exclusive) {
            return Err(GraphError::input(&field, "the domain is empty"));
        }
        if let Some(c) = &f.categories {
            if c.is_empty() || c.values().any(|v| !v.is_finite()) {
                return Err(GraphError::input(
                    &field,
                    "categories must map labels to finite codes",
                ));
            }
            if let Some((label, _)) = c.iter().find(|(_, &v)| !f.in_domain(v)) {
                return Err(GraphError::input(
                    &field,
                    format!(
                        "the code of `{label}` is outside the domain {}",
                        f.domain_text()
                    ),
                ));
            }
        }
        let (lo, hi) = f.norm_range();
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(GraphError::input(
                &field,
                "the normalisation range needs finite lo < hi (a one-point domain needs `norm`)",
            ));
        }
    }
    Ok(())
}

impl Schema {
    /// Checks names, tolerances and weights; families must have distinct names.
    pub fn validate(&self) -> Result<(), GraphError> {
        check_features(&self.environment, "schema.environment")?;
        if self.families.is_empty() {
            return Err(GraphError::input(
                "schema.families",
                "needs at least one family",
            ));
        }
        let mut seen = HashSet::new();
        for fam in &self.families {
            if fam.name.trim().is_empty() {
                return Err(GraphError::input(
                    "schema.families",
                    "family names must not be empty",
                ));
            }
            if !seen.insert(fam.name.as_str()) {
                return Err(GraphError::input(
                    &format!("schema.families.{}", fam.name),
                    "duplicate family",
                ));
            }
            check_features(&fam.features, &format!("schema.families.{}", fam.name))?;
        }
        if !(self.family_margin_weight.is_finite() && self.family_margin_weight >= 0.0) {
            return Err(GraphError::input(
                "schema.family_margin_weight",
                "must be a finite number ≥ 0",
            ));
        }
        Ok(())
    }

    /// Index of a family by name.
    pub fn family_index(&self, name: &str) -> Result<usize, GraphError> {
        self.families
            .iter()
            .position(|f| f.name == name)
            .ok_or_else(|| {
                let known: Vec<&str> = self.families.iter().map(|f| f.name.as_str()).collect();
                GraphError::input(
                    "family",
                    format!("unknown family `{name}` (known: {})", known.join(", ")),
                )
            })
    }

    pub fn task_layout(&self) -> TaskLayout {
        let mut slots: Vec<String> = Vec::new();
        let family_slots = self
            .families
            .iter()
            .map(|fam| {
                fam.features
                    .iter()
                    .map(|f| match slots.iter().position(|s| *s == f.name) {
                        Some(i) => i,
                        None => {
                            slots.push(f.name.clone());
                            slots.len() - 1
                        }
                    })
                    .collect()
            })
            .collect();
        TaskLayout {
            slots,
            family_slots,
        }
    }

    /// Parses a feature vector given positionally or by name (`field` names it in errors).
    pub fn parse_features(
        features: &[Feature],
        input: &FeatureInput,
        field: &str,
    ) -> Result<Vec<f64>, GraphError> {
        match input {
            FeatureInput::Vector(values) => {
                if values.len() != features.len() {
                    let names: Vec<&str> = features.iter().map(|f| f.name.as_str()).collect();
                    return Err(GraphError::input(
                        field,
                        format!(
                            "expected {} values ({}), got {}",
                            features.len(),
                            names.join(", "),
                            values.len()
                        ),
                    ));
                }
                features
                    .iter()
                    .zip(values)
                    .enumerate()
                    .map(|(i, (f, v))| f.value_of(v, &format!("{field}[{i}]")))
                    .collect()
            }
            FeatureInput::Named(map) => {
                by_name(features, map, field, |f, v, name| f.value_of(v, name))
            }
        }
    }
}

/// Maps a by-name object onto `features` in order: unknown and missing names are errors naming
/// `field.name`; `value` converts each present entry.
pub(crate) fn by_name<V, T>(
    features: &[Feature],
    map: &BTreeMap<String, V>,
    field: &str,
    value: impl Fn(&Feature, &V, &str) -> Result<T, GraphError>,
) -> Result<Vec<T>, GraphError> {
    if let Some(unknown) = map.keys().find(|k| !features.iter().any(|f| &f.name == *k)) {
        return Err(GraphError::input(
            &format!("{field}.{unknown}"),
            "unknown feature",
        ));
    }
    features
        .iter()
        .map(|f| {
            let name = format!("{field}.{}", f.name);
            let v = map
                .get(&f.name)
                .ok_or_else(|| GraphError::input(&name, "missing feature"))?;
            value(f, v, &name)
        })
        .collect()
}

/// Features as the family's positional vector or as an object by feature name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FeatureInput {
    Vector(Vec<serde_json::Value>),
    Named(BTreeMap<String, serde_json::Value>),
}

impl FeatureInput {
    pub fn numbers(values: &[f64]) -> FeatureInput {
        FeatureInput::Vector(values.iter().map(|&v| serde_json::json!(v)).collect())
    }
}

/// Per-feature normalisation bounds: `min` maps to 0 and `max` to 1 (docs/model.md#encoders). They come from
/// the schema (each feature's `norm`, else its domain), never from the library's samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

/// Normalised values within `[−SQUASH_FROM, 1 + SQUASH_FROM]` reach the encoders unchanged; beyond,
/// logarithmically compressed, so an in-domain value far outside the normalisation range (a
/// refined skill at d_ref = 5 m) stays distinct without feeding the encoders inputs in the
/// hundreds.
pub const SQUASH_FROM: f64 = 1.0;

/// The encoder input of a normalised value (identity near [0, 1], monotone, logarithmic beyond).
pub fn squash(x: f64) -> f64 {
    let (lo, hi) = (-SQUASH_FROM, 1.0 + SQUASH_FROM);
    if x > hi {
        hi + (x - hi).ln_1p()
    } else if x < lo {
        lo - (lo - x).ln_1p()
    } else {
        x
    }
}

impl Bounds {
    /// The declared normalisation ranges of `features`.
    pub fn of(features: &[Feature]) -> Bounds {
        let (min, max) = features.iter().map(Feature::norm_range).unzip();
        Bounds { min, max }
    }

    /// The task encoder's union slots: per slot, the widest declared range over the families.
    pub fn of_tasks(schema: &Schema, layout: &TaskLayout) -> Bounds {
        let mut min = vec![f64::INFINITY; layout.slots.len()];
        let mut max = vec![f64::NEG_INFINITY; layout.slots.len()];
        for (fam, slots) in schema.families.iter().zip(&layout.family_slots) {
            for (f, &slot) in fam.features.iter().zip(slots) {
                let (lo, hi) = f.norm_range();
                min[slot] = min[slot].min(lo);
                max[slot] = max[slot].max(hi);
            }
        }
        Bounds { min, max }
    }

    /// `(x - min) / (max - min)` for feature `j`; outside [0, 1] for values outside the range.
    pub fn normalise(&self, j: usize, x: f64) -> f64 {
        (x - self.min[j]) / (self.max[j] - self.min[j])
    }

    /// The encoder input of raw value `x` of feature `j`: normalised, then [`squash`]ed.
    pub fn encode(&self, j: usize, x: f64) -> f64 {
        squash(self.normalise(j, x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn paper() -> Schema {
        crate::manifest::tests::shipped().schema
    }

    #[test]
    fn messages_write_huge_and_tiny_values_in_exponent_form() {
        assert_eq!(num(1e308), "1e308");
        assert_eq!(num(-2.5e9), "-2.5e9");
        assert_eq!(num(1e-7), "1e-7");
        assert_eq!(num(0.4), "0.4");
        assert_eq!(num(-6.0), "-6");
        assert_eq!(num(0.0), "0");
    }

    #[test]
    fn paper_schema_is_valid_and_unions_shared_features() {
        let schema = paper();
        schema.validate().unwrap();
        let layout = schema.task_layout();
        assert_eq!(
            layout.slots,
            ["v_max", "v_min", "d_ref", "r_perc", "delta_h", "n_o", "r_atta"]
        );
        assert_eq!(layout.family_slots[1], vec![0, 1, 4, 5, 6]);
        assert_eq!(layout.input_dim(), 9);
    }

    #[test]
    fn categorical_labels_map_to_paper_codes() {
        let schema = paper();
        let env = FeatureInput::Vector(vec![json!("fixed"), json!(6)]);
        assert_eq!(
            Schema::parse_features(&schema.environment, &env, "environment").unwrap(),
            [1.0, 6.0]
        );
        let env = FeatureInput::Named(BTreeMap::from([
            ("boundary".to_string(), json!("periodic")),
            ("length".to_string(), json!(5.5)),
        ]));
        assert_eq!(
            Schema::parse_features(&schema.environment, &env, "environment").unwrap(),
            [0.0, 5.5]
        );
    }

    #[test]
    fn wrong_length_nan_strings_and_unknown_names_are_rejected_with_the_field() {
        let schema = paper();
        let fam = &schema.families[0].features;
        let err = Schema::parse_features(fam, &FeatureInput::numbers(&[1.0, 0.0, 0.4]), "task")
            .unwrap_err();
        assert!(
            err.to_string().contains("task") && err.to_string().contains("expected 4"),
            "{err}"
        );
        let nan = FeatureInput::Vector(vec![json!(1), json!(0), json!("NaN"), json!(3)]);
        let err = Schema::parse_features(fam, &nan, "task").unwrap_err();
        assert_eq!(err.field(), Some("task[2]"));
        let named = FeatureInput::Named(BTreeMap::from([("speed".to_string(), json!(1))]));
        assert_eq!(
            Schema::parse_features(fam, &named, "task")
                .unwrap_err()
                .field(),
            Some("task.speed")
        );
        assert!(schema.family_index("formation").is_err());
    }

    #[test]
    fn normalisation_uses_the_declared_ranges_not_the_library() {
        let schema = paper();
        let b = Bounds::of(&schema.environment);
        // boundary: no `norm`, so its domain [0, 1]; length: declared [5.5, 6.5]
        assert_eq!(
            (b.min.clone(), b.max.clone()),
            (vec![0.0, 5.5], vec![1.0, 6.5])
        );
        assert!((b.normalise(1, 6.0) - 0.5).abs() < 1e-12);
        let layout = schema.task_layout();
        let t = Bounds::of_tasks(&schema, &layout);
        assert_eq!((t.min[2], t.max[2]), (0.35, 0.85), "d_ref");
        assert_eq!((t.min[0], t.max[0]), (0.0, 10.0), "v_max: its domain");
        assert!(
            b.normalise(1, 100.0) > 90.0,
            "values outside the range normalise outside [0, 1]"
        );
        // the encoders see far values compressed, still ordered
        assert_eq!(squash(0.5), 0.5);
        assert_eq!(squash(-1.0), -1.0);
        assert!(squash(94.5) < 7.0 && squash(94.5) > squash(9.3) && squash(9.3) > 2.0);
        assert!(squash(-50.0) > -6.0 && squash(-50.0) < squash(-2.0));
    }

    #[test]
    fn values_outside_the_domain_are_rejected_naming_the_field() {
        let schema = paper();
        let adv = &schema.families[1].features;
        let task = |v: &[f64]| Schema::parse_features(adv, &FeatureInput::numbers(v), "task");
        task(&[1.0, 0.0, 1.0, 10.0, 2.0]).unwrap();
        for (bad, field, needle) in [
            ([1.0, 0.0, 1.0, 1e9, 0.3], "task[3]", "[1, 10]"),
            ([1.0, 0.0, 1.0, 0.0, 0.3], "task[3]", "[1, 10]"),
            ([1.0, 0.0, 1.0, 3.0, 0.0], "task[4]", "(0, 2]"),
            ([1.0, 0.0, 1.0, 3.0, 2.5], "task[4]", "(0, 2]"),
            ([11.0, 0.0, 1.0, 3.0, 0.3], "task[0]", "[0, 10]"),
            ([1.0, -6.0, 1.0, 3.0, 0.3], "task[1]", "[0, 10]"),
        ] {
            let err = task(&bad).unwrap_err();
            assert_eq!(err.field(), Some(field), "{bad:?}: {err}");
            assert!(err.to_string().contains(needle), "{err}");
        }
        let floc = &schema.families[0].features;
        let named = FeatureInput::Named(BTreeMap::from([
            ("v_max".to_string(), json!(1)),
            ("v_min".to_string(), json!(0)),
            ("d_ref".to_string(), json!(1e308)),
            ("r_perc".to_string(), json!(3)),
        ]));
        let err = Schema::parse_features(floc, &named, "task").unwrap_err();
        assert_eq!(err.field(), Some("task.d_ref"));
        // a number given as a string is checked too
        let env = FeatureInput::Vector(vec![json!("fixed"), json!("-6")]);
        let err = Schema::parse_features(&schema.environment, &env, "environment").unwrap_err();
        assert_eq!(err.field(), Some("environment[1]"), "{err}");
    }

    #[test]
    fn categorical_features_accept_only_their_codes_and_labels() {
        let schema = paper();
        let env = |v: serde_json::Value| {
            let input = FeatureInput::Vector(vec![v, json!(6)]);
            Schema::parse_features(&schema.environment, &input, "environment")
        };
        assert_eq!(env(json!(1)).unwrap()[0], 1.0);
        assert_eq!(env(json!(0.0)).unwrap()[0], 0.0);
        assert_eq!(env(json!("1")).unwrap()[0], 1.0);
        for bad in [json!(0.5), json!(2), json!("0.5"), json!("circular")] {
            let err = env(bad.clone()).unwrap_err();
            assert_eq!(err.field(), Some("environment[0]"), "{bad}: {err}");
            assert!(err.to_string().contains("fixed"), "{err}");
        }
    }

    #[test]
    fn a_schema_needs_sound_domains_and_ranges() {
        let check = |edit: &dyn Fn(&mut Feature)| {
            let mut schema = paper();
            edit(&mut schema.families[0].features[2]);
            schema.validate()
        };
        check(&|_| {}).unwrap();
        let bad: [&dyn Fn(&mut Feature); 5] = [
            &|f| f.min = f64::NAN,
            &|f| f.max = -1.0,
            &|f| f.norm = Some([0.5, 0.5]),
            &|f| {
                f.min = 1.0;
                f.max = 1.0;
                f.norm = Some([0.0, 2.0]);
                f.min_exclusive = true;
            },
            &|f| f.categories = Some(BTreeMap::from([("far".to_string(), 50.0)])),
        ];
        for edit in bad {
            let err = check(edit).unwrap_err();
            assert_eq!(err.field(), Some("schema.families.flocking.d_ref"), "{err}");
        }
        // a one-point domain is fine with a declared normalisation range
        check(&|f| {
            f.min = 1.0;
            f.max = 1.0;
            f.min_exclusive = false;
            f.norm = Some([0.0, 2.0]);
        })
        .unwrap();
    }

    #[test]
    fn duplicate_family_is_invalid() {
        let mut schema = paper();
        schema.families.push(schema.families[0].clone());
        assert!(schema.validate().is_err());
    }
}
