//! `/v1/schema` (get, add a task family) and the class listings `/v1/environments`, `/v1/tasks`.

use axum::extract::State;
use axum::http::StatusCode;
use axum::Json;
use skillgraph_graph::manifest::{EnvClass, TaskClass};
use skillgraph_graph::schema::Family;
use skillgraph_wire::schema::{EnvClassView, FamilyView, SchemaView, TaskClassView};

use super::extract::{Authorized, JsonBody, Operate, Read};
use super::problem::ApiError;
use super::AppState;
use skillgraph_wire::problem::Problem;

/// The feature schema: environment features and task families.
#[utoipa::path(
    get, path = "/v1/schema", tag = "schema",
    responses((status = 200, description = "The feature schema", body = SchemaView)),
    security((), ("bearer" = []))
)]
pub async fn get_schema(
    _: Authorized<Read>,
    State(state): State<AppState>,
) -> Result<Json<SchemaView>, ApiError> {
    Ok(Json(state.service.schema().await?.into()))
}

/// Adds a task family (the graph learns it at the next retrain).
#[utoipa::path(
    post, path = "/v1/schema/families", tag = "schema",
    request_body = FamilyView,
    responses(
        (status = 201, description = "The schema with the new family", body = SchemaView),
        (status = 409, description = "A family with this name exists", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid family (the field is named)", body = Problem, content_type = "application/problem+json"),
    ),
    security(("bearer" = []))
)]
pub async fn add_family(
    _: Authorized<Operate>,
    State(state): State<AppState>,
    JsonBody(family): JsonBody<FamilyView>,
) -> Result<(StatusCode, Json<SchemaView>), ApiError> {
    let family = Family {
        name: family.name,
        features: family.features.into_iter().map(Into::into).collect(),
    };
    Ok((
        StatusCode::CREATED,
        Json(state.service.add_family(family).await?.into()),
    ))
}

/// Every environment class, in the order they were added.
#[utoipa::path(
    get, path = "/v1/environments", tag = "schema",
    responses((status = 200, description = "Environment classes", body = Vec<EnvClassView>)),
    security((), ("bearer" = []))
)]
pub async fn environments(
    _: Authorized<Read>,
    State(state): State<AppState>,
) -> Result<Json<Vec<EnvClassView>>, ApiError> {
    let classes = state.service.env_classes().await?;
    Ok(Json(
        classes
            .into_iter()
            .map(|EnvClass { name, features }| EnvClassView { name, features })
            .collect(),
    ))
}

/// Every task class, in the order they were added.
#[utoipa::path(
    get, path = "/v1/tasks", tag = "schema",
    responses((status = 200, description = "Task classes", body = Vec<TaskClassView>)),
    security((), ("bearer" = []))
)]
pub async fn tasks(
    _: Authorized<Read>,
    State(state): State<AppState>,
) -> Result<Json<Vec<TaskClassView>>, ApiError> {
    let classes = state.service.task_classes().await?;
    Ok(Json(
        classes
            .into_iter()
            .map(
                |TaskClass {
                     name,
                     family,
                     features,
                 }| TaskClassView {
                    name,
                    family,
                    features,
                },
            )
            .collect(),
    ))
}
