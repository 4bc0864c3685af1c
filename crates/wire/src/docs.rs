//! OpenAPI schemas for values the engine keeps as free-form JSON: feature inputs (positional
//! vector or object by name) and class values (number, `[lo, hi]` range or category label).

use utoipa::openapi::schema::{
    ArrayBuilder, ObjectBuilder, OneOfBuilder, Schema, SchemaType, Type,
};
use utoipa::openapi::RefOr;

fn scalar() -> Schema {
    ObjectBuilder::new()
        .schema_type(SchemaType::Array(vec![Type::Number, Type::String]))
        .description(Some(
            "A finite number, or a category label (e.g. `fixed`) or a number written as a string",
        ))
        .into()
}

/// `[1, 6]` in the family's feature order, or `{"boundary": "fixed", "length": 6}`.
pub fn features() -> Schema {
    OneOfBuilder::new()
        .item(ArrayBuilder::new().items(RefOr::T(scalar())))
        .item(ObjectBuilder::new().additional_properties(Some(scalar())))
        .description(Some(
            "Features as a positional vector (paper order) or as an object by feature name",
        ))
        .into()
}

/// A class value: a number (widened by the feature's tolerance), `[lo, hi]`, or a label.
pub fn class_value() -> Schema {
    OneOfBuilder::new()
        .item(ObjectBuilder::new().schema_type(Type::Number))
        .item(
            ArrayBuilder::new()
                .items(RefOr::T(
                    ObjectBuilder::new().schema_type(Type::Number).into(),
                ))
                .min_items(Some(2))
                .max_items(Some(2)),
        )
        .item(ObjectBuilder::new().schema_type(Type::String))
        .into()
}

/// An object of class values by feature name.
pub fn class_features() -> Schema {
    ObjectBuilder::new()
        .additional_properties(Some(class_value()))
        .description(Some(
            "Feature name → number, `[lo, hi]` range or category label",
        ))
        .into()
}

/// Any JSON object (engine metadata such as a training configuration or losses).
pub fn object() -> Schema {
    ObjectBuilder::new().schema_type(Type::Object).into()
}

/// Any JSON object, or `null`.
pub fn object_or_null() -> Schema {
    ObjectBuilder::new()
        .schema_type(SchemaType::Array(vec![Type::Object, Type::Null]))
        .into()
}
