//! `/v1/schema` and the class listings `/v1/environments`, `/v1/tasks`: the feature schema,
//! task families and classes as the API shows them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use skillgraph_graph::manifest::ClassValue;
use skillgraph_graph::schema::{Family, Feature};
use skillgraph_graph::Schema;
use utoipa::ToSchema;

/// One named feature of the environment or of a task family.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FeatureView {
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// Lower end of the feature's domain: values below (or equal, if `min_exclusive`) are rejected.
    pub min: f64,
    /// Upper end of the feature's domain: values above (or equal, if `max_exclusive`) are rejected.
    pub max: f64,
    #[serde(default)]
    pub min_exclusive: bool,
    #[serde(default)]
    pub max_exclusive: bool,
    /// `[lo, hi]` mapped onto [0, 1] for the encoders and margins (default: `[min, max]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub norm: Option<[f64; 2]>,
    /// Half-width given to a bare class value, and slack of the blend span guard.
    pub tolerance: f64,
    /// Weight of this feature in the soft-sample margin.
    pub margin_weight: f64,
    /// Category label → numeric code, for categorical features.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub categories: Option<BTreeMap<String, f64>>,
}

/// A task family and its ordered features (the positional vector order).
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"name": "formation", "features": [
    {"name": "v_max", "unit": "m/s", "min": 0.0, "max": 10.0, "tolerance": 0.05, "margin_weight": 0.0},
    {"name": "spacing", "unit": "m", "min": 0.0, "max": 5.0, "min_exclusive": true, "norm": [0.2, 1.0], "tolerance": 0.05, "margin_weight": 5.0}
]}))]
pub struct FamilyView {
    pub name: String,
    pub features: Vec<FeatureView>,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct SchemaView {
    pub environment: Vec<FeatureView>,
    pub families: Vec<FamilyView>,
    /// Margin weight of a family mismatch between two task samples.
    pub family_margin_weight: f64,
}

impl From<Feature> for FeatureView {
    fn from(f: Feature) -> Self {
        let Feature {
            name,
            unit,
            min,
            max,
            min_exclusive,
            max_exclusive,
            norm,
            tolerance,
            margin_weight,
            categories,
        } = f;
        FeatureView {
            name,
            unit,
            min,
            max,
            min_exclusive,
            max_exclusive,
            norm,
            tolerance,
            margin_weight,
            categories,
        }
    }
}

impl From<FeatureView> for Feature {
    fn from(f: FeatureView) -> Self {
        let FeatureView {
            name,
            unit,
            min,
            max,
            min_exclusive,
            max_exclusive,
            norm,
            tolerance,
            margin_weight,
            categories,
        } = f;
        Feature {
            name,
            unit,
            min,
            max,
            min_exclusive,
            max_exclusive,
            norm,
            tolerance,
            margin_weight,
            categories,
        }
    }
}

impl From<Family> for FamilyView {
    fn from(f: Family) -> Self {
        FamilyView {
            name: f.name,
            features: f.features.into_iter().map(Into::into).collect(),
        }
    }
}

impl From<Schema> for SchemaView {
    fn from(s: Schema) -> Self {
        let Schema {
            environment,
            families,
            family_margin_weight,
        } = s;
        SchemaView {
            environment: environment.into_iter().map(Into::into).collect(),
            families: families.into_iter().map(Into::into).collect(),
            family_margin_weight,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct EnvClassView {
    pub name: String,
    #[schema(schema_with = crate::docs::class_features)]
    pub features: BTreeMap<String, ClassValue>,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct TaskClassView {
    pub name: String,
    pub family: String,
    #[schema(schema_with = crate::docs::class_features)]
    pub features: BTreeMap<String, ClassValue>,
}
