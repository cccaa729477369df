//! `/v1/datasets`: datasets, tasks, observations.

use axum::Extension;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::IntoResponse;
use mtgp_core::Datasets;
use mtgp_core::datasets::Upload;
use mtgp_core::datasets::views::{
    CreateDataset, CreateTask, DatasetList, DatasetView, Inserted, ObservationPage,
    ObservationQuery, ObservationsUpload, TaskList, TaskView, UploadQuery,
};
use mtgp_core::idempotency::RequestKey;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::AppState;
use super::error::{ApiResult, Problem};
use super::extract::{Body, Json, Path, Query};

/// The routes of this file.
pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(create_dataset, list_datasets))
        .routes(routes!(get_dataset, delete_dataset))
        .routes(routes!(create_task, list_tasks))
        .routes(routes!(upload_observations, list_observations))
}

/// Create a dataset.
#[utoipa::path(post, path = "/v1/datasets", tag = "datasets", request_body = CreateDataset,
    params(("Idempotency-Key" = Option<String>, Header, description = "Makes a retry safe: the same key with the same request within 24 hours gets the first answer (with `Idempotent-Replayed: true`) and stores nothing again; the same key with another request is a 422. A random UUID per request, say.", min_length = 1, max_length = 255, pattern = "^[!-~]+$")),
    responses((status = 201, description = "the dataset was created", body = DatasetView, headers(("Location" = String, description = "`/v1/datasets/{id}` of the new dataset"))), (status = 409, description = "a dataset of that name exists", body = Problem), (status = 413, body = Problem, description = "body over --body-limit-mb"), (status = 422, description = "the body is invalid; `errors[]` names the fields", body = Problem)))]
async fn create_dataset(
    State(s): State<Datasets>,
    key: Option<Extension<RequestKey>>,
    Json(req): Json<CreateDataset>,
) -> ApiResult<impl IntoResponse> {
    let key = key.as_ref().map(|k| &k.0);
    let view = s.create(req, key).await?;
    let location = super::idempotency::location("/v1/datasets", &view.id);
    Ok((StatusCode::CREATED, location, axum::Json(view)))
}

/// Every dataset.
#[utoipa::path(get, path = "/v1/datasets", tag = "datasets", responses((status = 200, description = "every dataset", body = DatasetList)))]
async fn list_datasets(State(s): State<Datasets>) -> ApiResult<axum::Json<DatasetList>> {
    Ok(axum::Json(DatasetList {
        datasets: s.list().await?,
    }))
}

/// A dataset by id or name.
#[utoipa::path(get, path = "/v1/datasets/{dataset}", tag = "datasets",
    params(("dataset" = String, Path, description = "Dataset id or name")),
    responses((status = 200, description = "the dataset", body = DatasetView), (status = 404, description = "no dataset has that id or name", body = Problem)))]
async fn get_dataset(
    State(s): State<Datasets>,
    Path(key): Path<String>,
) -> ApiResult<axum::Json<DatasetView>> {
    Ok(axum::Json(s.get(&key).await?))
}

/// Delete a dataset with its tasks and rows (models keep their own copies).
#[utoipa::path(delete, path = "/v1/datasets/{dataset}", tag = "datasets",
    params(("dataset" = String, Path, description = "Dataset id or name")),
    responses((status = 204, description = "the dataset, its tasks and its rows were deleted"), (status = 404, description = "no dataset has that id or name", body = Problem), (status = 409, body = Problem, description = "models are training on it")))]
async fn delete_dataset(
    State(s): State<Datasets>,
    Path(key): Path<String>,
) -> ApiResult<StatusCode> {
    s.delete(&key).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// Create a task.
#[utoipa::path(post, path = "/v1/datasets/{dataset}/tasks", tag = "datasets", request_body = CreateTask,
    params(("dataset" = String, Path, description = "Dataset id or name"), ("Idempotency-Key" = Option<String>, Header, description = "Makes a retry safe: the same key with the same request within 24 hours gets the first answer (with `Idempotent-Replayed: true`) and stores nothing again; the same key with another request is a 422. A random UUID per request, say.", min_length = 1, max_length = 255, pattern = "^[!-~]+$")),
    responses((status = 201, description = "the task was created", body = TaskView), (status = 404, description = "no dataset has that id or name", body = Problem), (status = 409, description = "the dataset has a task of that name", body = Problem), (status = 413, body = Problem, description = "body over --body-limit-mb"),
        (status = 422, description = "the body is invalid; `errors[]` names the fields", body = Problem)))]
async fn create_task(
    State(s): State<Datasets>,
    Path(key): Path<String>,
    request: Option<Extension<RequestKey>>,
    Json(req): Json<CreateTask>,
) -> ApiResult<impl IntoResponse> {
    let request = request.as_ref().map(|k| &k.0);
    Ok((
        StatusCode::CREATED,
        axum::Json(s.create_task(&key, req, request).await?),
    ))
}

/// The tasks of a dataset with their row counts.
#[utoipa::path(get, path = "/v1/datasets/{dataset}/tasks", tag = "datasets",
    params(("dataset" = String, Path, description = "Dataset id or name")),
    responses((status = 200, description = "the dataset's tasks with their row counts", body = TaskList), (status = 404, description = "no dataset has that id or name", body = Problem)))]
async fn list_tasks(
    State(s): State<Datasets>,
    Path(key): Path<String>,
) -> ApiResult<axum::Json<TaskList>> {
    Ok(axum::Json(TaskList {
        tasks: s.tasks(&key).await?,
    }))
}

/// Upload rows, all or nothing: JSON, or `text/csv` with header `task,<columns>`.
#[utoipa::path(post, path = "/v1/datasets/{dataset}/observations", tag = "datasets",
    params(("dataset" = String, Path, description = "Dataset id or name"), UploadQuery, ("Idempotency-Key" = Option<String>, Header, description = "Makes a retry safe: the same key with the same request within 24 hours gets the first answer (with `Idempotent-Replayed: true`) and stores nothing again; the same key with another request is a 422. A random UUID per request, say.", min_length = 1, max_length = 255, pattern = "^[!-~]+$")),
    request_body(content(
        (ObservationsUpload = "application/json"),
        (String = "text/csv", example = json!("task,p1,c4\n0g,0.0,0.1213\n0g,0.03,0.1219\n"))
    )),
    responses((status = 201, description = "every row was stored", body = Inserted), (status = 400, description = "the body does not parse (JSON or CSV)", body = Problem), (status = 404, description = "no dataset has that id or name", body = Problem),
        (status = 413, body = Problem, description = "body over --body-limit-mb"), (status = 415, description = "the body is neither `application/json` nor `text/csv`", body = Problem),
        (status = 422, body = Problem, description = "invalid, or more rows than --max-upload-rows")))]
async fn upload_observations(
    State(s): State<Datasets>,
    Path(key): Path<String>,
    Query(q): Query<UploadQuery>,
    request: Option<Extension<RequestKey>>,
    body: Body,
) -> ApiResult<impl IntoResponse> {
    let upload = Upload {
        media_type: &body.media_type,
        bytes: &body.bytes,
    };
    let request = request.as_ref().map(|k| &k.0);
    let inserted = s.upload(&key, upload, q.create_tasks, request).await?;
    Ok((StatusCode::CREATED, axum::Json(Inserted { inserted })))
}

/// A page of rows, oldest first.
#[utoipa::path(get, path = "/v1/datasets/{dataset}/observations", tag = "datasets",
    params(("dataset" = String, Path, description = "Dataset id or name"), ObservationQuery),
    responses((status = 200, description = "a page of rows and the cursor of the next", body = ObservationPage), (status = 404, description = "no dataset has that id or name", body = Problem), (status = 422, description = "a query parameter is invalid (the cursor, the limit or the task), named in `errors[].field`", body = Problem)))]
async fn list_observations(
    State(s): State<Datasets>,
    Path(key): Path<String>,
    Query(q): Query<ObservationQuery>,
) -> ApiResult<axum::Json<ObservationPage>> {
    Ok(axum::Json(s.observations(&key, q).await?))
}
