//! The feature schema (SPEC §2): environment features, task families with ordered features,
//! per-feature tolerance and margin weight, categorical encodings. Families are data, not code.

use std::collections::{BTreeMap, HashSet};

use serde::{Deserialize, Serialize};

use crate::GraphError;

/// One named numeric (or categorical) feature of an environment or a task family.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Feature {
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// Half-width given to a bare class value when sampling, and slack of the blend span guard.
    pub tolerance: f64,
    /// Weight k_j of this feature in the soft-sample margin δ (SPEC §3.3).
    pub margin_weight: f64,
    /// Categorical features: label → numeric code (paper: `fixed` = 1, `periodic` = 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub categories: Option<BTreeMap<String, f64>>,
}

impl Feature {
    /// The numeric value of a JSON value for this feature: a finite number or a category label.
    pub fn value_of(&self, value: &serde_json::Value, field: &str) -> Result<f64, GraphError> {
        match value {
            serde_json::Value::Number(n) => {
                let x = n.as_f64().filter(|x| x.is_finite());
                x.ok_or_else(|| GraphError::input(field, "must be a finite number"))
            }
            serde_json::Value::String(label) => self.code_of(label, field),
            _ => Err(GraphError::input(field, "must be a finite number")),
        }
    }

    /// The code of a category label, or the label parsed as a finite number.
    pub fn code_of(&self, label: &str, field: &str) -> Result<f64, GraphError> {
        if let Some(code) = self.categories.as_ref().and_then(|c| c.get(label)) {
            return Ok(*code);
        }
        match label.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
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
    /// Margin weight of a family mismatch between two task samples (ref: 15, SPEC §3.3).
    pub family_margin_weight: f64,
}

/// Where each family's features sit in the task encoder input: family one-hot ⊕ the union of
/// all families' features by name (absent ones 0), SPEC §3.1.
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
        if let Some(c) = &f.categories {
            if c.is_empty() || c.values().any(|v| !v.is_finite()) {
                return Err(GraphError::input(
                    &field,
                    "categories must map labels to finite codes",
                ));
            }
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

/// Per-feature min–max normalisation bounds, widened by [`BOUND_WIDENING`] (SPEC §3.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

/// Bounds are widened by this much on each side so a constant feature still normalises (SPEC §3.1).
pub const BOUND_WIDENING: f64 = 1e-6;

impl Bounds {
    /// Min–max over the rows of `values` (each `dim` wide); `present` marks which entries count.
    pub fn fit(dim: usize, rows: impl Iterator<Item = (Vec<f64>, Vec<bool>)>) -> Bounds {
        let mut min = vec![f64::INFINITY; dim];
        let mut max = vec![f64::NEG_INFINITY; dim];
        for (row, present) in rows {
            for j in 0..dim {
                if present[j] {
                    min[j] = min[j].min(row[j]);
                    max[j] = max[j].max(row[j]);
                }
            }
        }
        for j in 0..dim {
            if !min[j].is_finite() {
                min[j] = 0.0;
                max[j] = 0.0;
            }
            min[j] -= BOUND_WIDENING;
            max[j] += BOUND_WIDENING;
        }
        Bounds { min, max }
    }

    /// `(x - min) / (max - min)` for feature `j`; outside [0, 1] for values outside the bounds.
    pub fn normalise(&self, j: usize, x: f64) -> f64 {
        (x - self.min[j]) / (self.max[j] - self.min[j])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn paper() -> Schema {
        crate::library::tests::shipped().schema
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
    fn normalisation_is_min_max_with_widened_bounds() {
        let b = Bounds::fit(
            1,
            [(vec![2.0], vec![true]), (vec![4.0], vec![true])].into_iter(),
        );
        assert!((b.normalise(0, 3.0) - 0.5).abs() < 1e-9);
        assert!((b.normalise(0, 2.0) - 1e-6 / (2.0 + 2e-6)).abs() < 1e-12);
        assert!(
            b.normalise(0, 6.0) > 1.9,
            "values outside the bounds normalise outside [0, 1]"
        );
    }

    #[test]
    fn duplicate_family_is_invalid() {
        let mut schema = paper();
        schema.families.push(schema.families[0].clone());
        assert!(schema.validate().is_err());
    }
}
