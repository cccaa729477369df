//! `/v1/models`: training, status, prediction, adaptation, evaluation, suggestions.

use axum::Extension;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use mtgp_core::adapt::{AdaptOutcome, AdaptRequest};
use mtgp_core::idempotency::RequestKey;
use mtgp_core::models::ModelConfig;
use mtgp_core::models::views::{ModelList, ModelTasks, ModelView};
use mtgp_core::predict::views::{
    EvaluateRequest, EvaluateResponse, PredictRequest, PredictResponse,
};
use mtgp_core::suggest::views::{SuggestRequest, SuggestResponse};
use mtgp_core::{Adapter, Models, Predictor, Suggester};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::AppState;
use super::error::{ApiResult, Problem};
use super::extract::{Json, Path};

/// The routes of this file.
pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(create_model, list_models))
        .routes(routes!(get_model, delete_model))
        .routes(routes!(cancel_model))
        .routes(routes!(model_tasks))
        .routes(routes!(predict))
        .routes(routes!(adapt))
        .routes(routes!(evaluate))
        .routes(routes!(suggest))
}

/// Queue a model for training: one MTGP per output.
#[utoipa::path(post, path = "/v1/models", tag = "models", request_body = ModelConfig,
    params(("Idempotency-Key" = Option<String>, Header, description = "Makes a retry safe: the same key with the same request within 24 hours gets the first answer (with `Idempotent-Replayed: true`) and stores nothing again; the same key with another request is a 422. A random UUID per request, say.", min_length = 1, max_length = 255, pattern = "^[!-~]+$")),
    responses((status = 202, body = ModelView, description = "queued", headers(("Location" = String, description = "`/v1/models/{id}` of the model"))), (status = 400, description = "the body does not parse", body = Problem),
        (status = 404, description = "the dataset is unknown", body = Problem),
        (status = 409, body = Problem, description = "the dataset has --max-training-per-dataset models queued or training"),
        (status = 413, body = Problem, description = "body over --body-limit-mb"), (status = 422, body = Problem, description = "invalid, or restarts/max_iterations over --max-restarts/--max-iterations")))]
async fn create_model(
    State(s): State<Models>,
    request: Option<Extension<RequestKey>>,
    Json(cfg): Json<ModelConfig>,
) -> ApiResult<impl IntoResponse> {
    let request = request.as_ref().map(|k| &k.0);
    let view = s.create(cfg, request).await?;
    let location = super::idempotency::location("/v1/models", &view.id);
    Ok((StatusCode::ACCEPTED, location, axum::Json(view)))
}

/// Every model.
#[utoipa::path(get, path = "/v1/models", tag = "models", responses((status = 200, description = "every model", body = ModelList)))]
async fn list_models(State(s): State<Models>) -> ApiResult<axum::Json<ModelList>> {
    Ok(axum::Json(ModelList {
        models: s.list().await?,
    }))
}

/// A model: status, progress, config, parent, error, training report.
#[utoipa::path(get, path = "/v1/models/{id}", tag = "models", params(("id" = String, Path, description = "Model id")),
    responses((status = 200, description = "the model, with its progress while it trains", body = ModelView), (status = 404, description = "no model has that id", body = Problem)))]
async fn get_model(
    State(s): State<Models>,
    Path(id): Path<String>,
) -> ApiResult<axum::Json<ModelView>> {
    Ok(axum::Json(s.get(&id).await?))
}

/// Delete a model that is not training.
#[utoipa::path(delete, path = "/v1/models/{id}", tag = "models", params(("id" = String, Path, description = "Model id")),
    responses((status = 204, description = "the model was deleted"), (status = 404, description = "no model has that id", body = Problem), (status = 409, description = "the model is queued or training: cancel it first", body = Problem)))]
async fn delete_model(State(s): State<Models>, Path(id): Path<String>) -> ApiResult<StatusCode> {
    s.delete(&id).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// Cancel a queued or training model (a running fit stops at its next heartbeat).
#[utoipa::path(post, path = "/v1/models/{id}/cancel", tag = "models", params(("id" = String, Path, description = "Model id")),
    responses((status = 200, description = "the model, now cancelled", body = ModelView), (status = 404, description = "no model has that id", body = Problem), (status = 409, description = "the model is neither queued nor training", body = Problem)))]
async fn cancel_model(
    State(s): State<Models>,
    Path(id): Path<String>,
) -> ApiResult<axum::Json<ModelView>> {
    Ok(axum::Json(s.cancel(&id).await?))
}

/// Per output: tasks, features, similarity matrix, rows per task.
#[utoipa::path(get, path = "/v1/models/{id}/tasks", tag = "models", params(("id" = String, Path, description = "Model id")),
    responses((status = 200, description = "per output: the tasks, their features and similarity matrix", body = ModelTasks), (status = 404, description = "no model has that id", body = Problem), (status = 409, description = "the model is not ready", body = Problem)))]
async fn model_tasks(
    State(s): State<Models>,
    Path(id): Path<String>,
) -> ApiResult<axum::Json<ModelTasks>> {
    Ok(axum::Json(s.tasks(&id).await?))
}

/// Predict a task at points: mean and variance per output.
#[utoipa::path(post, path = "/v1/models/{id}/predict", tag = "models", request_body = PredictRequest,
    params(("id" = String, Path, description = "Model id")),
    responses((status = 200, description = "per output: the mean and the variances at every point", body = PredictResponse), (status = 400, description = "the body does not parse", body = Problem), (status = 404, description = "no model has that id", body = Problem),
        (status = 409, description = "the model is not ready, or the task is not one it knows", body = Problem), (status = 413, body = Problem, description = "body over --body-limit-mb"),
        (status = 422, body = Problem, description = "invalid, or more points than --max-predict-points"), (status = 503, body = Problem, description = "over --max-concurrent-predictions; retry after Retry-After seconds", headers(("Retry-After" = u64, description = "seconds to wait")))))]
async fn predict(
    State(s): State<AppState>,
    Path(id): Path<String>,
    Json(req): Json<PredictRequest>,
) -> ApiResult<axum::Json<PredictResponse>> {
    // The service's state itself rather than a `Predictor` drawn from it (one more shared count
    // per request): this is the route a robot calls many times a second.
    Ok(axum::Json(s.predictor().predict(&id, req).await?))
}

/// Adapt to a new load from a few rows: 201 with a ready child (`new_task`, `none`), 202 with a
/// queued retrain (`all`). The rows are stored in the dataset.
#[utoipa::path(post, path = "/v1/models/{id}/adapt", tag = "models", request_body = AdaptRequest,
    params(("id" = String, Path, description = "Model id"), ("Idempotency-Key" = Option<String>, Header, description = "Makes a retry safe: the same key with the same request within 24 hours gets the first answer (with `Idempotent-Replayed: true`) and stores nothing again; the same key with another request is a 422. A random UUID per request, say.", min_length = 1, max_length = 255, pattern = "^[!-~]+$")),
    responses((status = 201, body = ModelView, description = "ready child", headers(("Location" = String, description = "`/v1/models/{id}` of the model"))), (status = 202, body = ModelView, description = "queued retrain", headers(("Location" = String, description = "`/v1/models/{id}` of the model"))),
        (status = 400, description = "the body does not parse", body = Problem), (status = 404, description = "no model has that id", body = Problem),
        (status = 409, body = Problem, description = "the parent is not ready, or (`all`) the dataset has --max-training-per-dataset models queued or training"),
        (status = 413, body = Problem, description = "body over --body-limit-mb"),
        (status = 422, body = Problem, description = "invalid, or more rows than --max-upload-rows")))]
async fn adapt(
    State(s): State<Adapter>,
    Path(id): Path<String>,
    request: Option<Extension<RequestKey>>,
    Json(req): Json<AdaptRequest>,
) -> ApiResult<Response> {
    let request = request.as_ref().map(|k| &k.0);
    Ok(match s.adapt(&id, req, request).await? {
        AdaptOutcome::Ready(m) => {
            let location = super::idempotency::location("/v1/models", &m.id);
            (StatusCode::CREATED, location, axum::Json(m)).into_response()
        }
        AdaptOutcome::Queued(m) => {
            let location = super::idempotency::location("/v1/models", &m.id);
            (StatusCode::ACCEPTED, location, axum::Json(m)).into_response()
        }
    })
}

/// Held-out nLL and RMSE of a task's rows, per output.
#[utoipa::path(post, path = "/v1/models/{id}/evaluate", tag = "models", request_body = EvaluateRequest,
    params(("id" = String, Path, description = "Model id")),
    responses((status = 200, description = "per output: the held-out nLL and RMSE of the rows", body = EvaluateResponse), (status = 400, description = "the body does not parse", body = Problem), (status = 404, description = "no model has that id", body = Problem),
        (status = 409, description = "the model is not ready, or the task is not one it knows", body = Problem), (status = 413, body = Problem, description = "body over --body-limit-mb"),
        (status = 422, body = Problem, description = "invalid, or more rows than --max-predict-points"), (status = 503, body = Problem, description = "over --max-concurrent-predictions; retry after Retry-After seconds", headers(("Retry-After" = u64, description = "seconds to wait")))))]
async fn evaluate(
    State(s): State<Predictor>,
    Path(id): Path<String>,
    Json(req): Json<EvaluateRequest>,
) -> ApiResult<axum::Json<EvaluateResponse>> {
    Ok(axum::Json(s.evaluate(&id, req).await?))
}

/// Which inputs to measure next for a task, in order, each with the criterion once it is measured:
/// greedy on the task's posterior over the candidates (given, or a grid over bounds). For a new
/// task, give the rows measured so far as `observations`: the model adapted to them (not stored).
#[utoipa::path(post, path = "/v1/models/{id}/suggest", tag = "models", request_body = SuggestRequest,
    params(("id" = String, Path, description = "Model id")),
    responses((status = 200, description = "the inputs to measure, in order, with the criterion before and after each", body = SuggestResponse), (status = 400, description = "the body does not parse", body = Problem), (status = 404, description = "no model has that id", body = Problem),
        (status = 409, description = "the model is not ready, or its dataset was deleted (with observations)", body = Problem), (status = 413, body = Problem, description = "body over --body-limit-mb"),
        (status = 422, body = Problem, description = "invalid: the task, count, candidates, bounds, grid, outputs or observations (the field is named)"), (status = 503, body = Problem, description = "over --max-concurrent-predictions; retry after Retry-After seconds", headers(("Retry-After" = u64, description = "seconds to wait")))))]
async fn suggest(
    State(s): State<Suggester>,
    Path(id): Path<String>,
    Json(req): Json<SuggestRequest>,
) -> ApiResult<axum::Json<SuggestResponse>> {
    Ok(axum::Json(s.suggest(&id, req).await?))
}
