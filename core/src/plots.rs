//! The dashboard's plots of a ready model (`docs/dashboard.md` §1): its predictions from the
//! prediction pipeline, the plot drawn by `mtgp-plot` on the blocking pool. The HTTP edge hands
//! over the decoded query pairs and serves the SVG string returned.

mod query;

use std::collections::HashMap;

use mtgp_gp::{ModelKind, Posterior, TrainingData};
use mtgp_plot::{
    BandPlot, BandSeries, FeaturesPlot, PlotError, SimilarityPlot, TaskFeatures, band_svg,
    features_svg, similarity_svg,
};

use crate::loaded::LoadedModel;
use crate::suggest::views::{SuggestCriterion, SuggestRequest};
use crate::{CoreError, CoreResult, Models, Predictor, Suggester, blocking};
use query::{
    BandQuery, PlotQuery, QueryError, axis_label, band_title, resolve_band_slice, resolve_output,
    resolve_tasks,
};

/// The plot use cases.
#[derive(Clone)]
pub struct Plots {
    predictor: Predictor,
    models: Models,
    suggester: Suggester,
}

/// A query parameter the plot cannot take: a 422 naming it.
fn invalid(e: QueryError) -> CoreError {
    CoreError::invalid(e.field, e.message)
}

/// A plot input the renderer refuses (inconsistent data, e.g. a prediction that is not finite):
/// a 422, naming the plot's own field.
fn unplottable(e: PlotError) -> CoreError {
    match e {
        PlotError::Draw(message) => CoreError::Internal(anyhow::anyhow!(message)),
        other => CoreError::invalid("plot", other.to_string()),
    }
}

/// Draws on the blocking pool: plotters' layout and text measuring are CPU work.
async fn draw(
    f: impl FnOnce() -> Result<String, PlotError> + Send + 'static,
) -> CoreResult<String> {
    blocking(f).await?.map_err(unplottable)
}

/// The posterior of `output` in a loaded model.
fn posterior_of<'a>(model: &'a LoadedModel, output: &str) -> CoreResult<&'a Posterior> {
    model
        .output(output)
        .ok_or_else(|| CoreError::invalid("output", format!("{output} is not an output")))
}

/// The training data of `output` in a loaded model (original units).
fn output_data<'a>(model: &'a LoadedModel, output: &str) -> CoreResult<&'a TrainingData> {
    posterior_of(model, output).map(|p| p.model().data())
}

impl Plots {
    pub(crate) fn new(predictor: Predictor, models: Models, suggester: Suggester) -> Self {
        Self {
            predictor,
            models,
            suggester,
        }
    }

    /// `GET /v1/models/{id}/plots/band.svg`: mean ± 2σ per task over one input, the others held.
    pub async fn band(&self, id: &str, pairs: &[(String, String)]) -> CoreResult<String> {
        let model = self.predictor.model(id).await?;
        let q = BandQuery::from_pairs(pairs).map_err(invalid)?;
        let output =
            resolve_output(q.common.output.as_deref(), &model.output_names()).map_err(invalid)?;
        let data = output_data(&model, &output)?;
        let task_names = data.task_names().to_vec();
        let tasks = resolve_tasks(&q.tasks, &task_names).map_err(invalid)?;
        let dim = data.dim();
        let training_inputs: Vec<Vec<f64>> =
            data.inputs().chunks(dim).map(<[f64]>::to_vec).collect();
        let slice = resolve_band_slice(&q, model.inputs(), &training_inputs).map_err(invalid)?;
        let new_tasks = self.adapted_tasks(id, &model, &output).await;
        let (lo, hi) = (slice.grid[0], slice.grid[slice.grid.len() - 1]);
        let points: Vec<f64> = slice.rows.iter().flatten().copied().collect();
        let mut series = Vec::with_capacity(tasks.len());
        for task in &tasks {
            let t = data
                .task_index(task)
                .ok_or_else(|| CoreError::invalid("task", format!("unknown task {task:?}")))?;
            let predicted = self
                .predictor
                .predict_task(model.clone(), task, "task", points.clone(), false)
                .await?;
            let prediction = predicted
                .into_iter()
                .find(|(name, _)| *name == output)
                .map(|(_, p)| p)
                .ok_or_else(|| CoreError::Internal(anyhow::anyhow!("no prediction of {output}")))?;
            let (train_x, train_y) = (0..data.len())
                .filter(|&i| data.tasks()[i] == t)
                .map(|i| (data.input(i)[slice.input_index], data.outputs()[i]))
                .filter(|(x, _)| (lo..=hi).contains(x))
                .unzip();
            series.push(BandSeries {
                task: task.clone(),
                mean: prediction.mean,
                variance: if q.include_noise {
                    prediction.noisy_variance
                } else {
                    prediction.latent_variance
                },
                truth: None,
                train_x,
                train_y,
                new_task: new_tasks.contains(task),
                suggested_x: Vec::new(),
                palette_index: Some(t),
            });
        }
        if q.suggest > 0 {
            for s in series.iter_mut().filter(|s| s.new_task) {
                s.suggested_x = self
                    .suggested(id, &s.task, &output, &slice.rows, q.suggest)
                    .await?
                    .into_iter()
                    .map(|k| slice.grid[k])
                    .collect();
            }
        }
        let plot = BandPlot {
            title: band_title(&output, &slice, &tasks),
            x_label: axis_label(&slice.input),
            y_label: axis_label(&output),
            grid: slice.grid,
            series,
            size: q.common.size,
        };
        draw(move || band_svg(&plot)).await
    }

    /// `GET /v1/models/{id}/plots/features.svg`: the learned task features, labelled.
    pub async fn features(&self, id: &str, pairs: &[(String, String)]) -> CoreResult<String> {
        let model = self.predictor.model(id).await?;
        let q = PlotQuery::from_pairs(pairs).map_err(invalid)?;
        let output = resolve_output(q.output.as_deref(), &model.output_names()).map_err(invalid)?;
        let fitted = posterior_of(&model, &output)?.model();
        let features = fitted
            .task_features()
            .ok_or_else(|| CoreError::invalid("output", "this model has no task features"))?;
        let tasks = TaskFeatures::of_tasks(fitted.data().task_names(), features);
        let plot = FeaturesPlot {
            title: if model.shared_features() {
                "task features shared by all outputs".to_owned()
            } else {
                format!("task features for {output}")
            },
            tasks,
            size: q.size,
        };
        draw(move || features_svg(&plot)).await
    }

    /// `GET /v1/models/{id}/plots/similarity.svg`: the task similarity matrix `K_t` as a heat map.
    pub async fn similarity(&self, id: &str, pairs: &[(String, String)]) -> CoreResult<String> {
        let model = self.predictor.model(id).await?;
        let q = PlotQuery::from_pairs(pairs).map_err(invalid)?;
        let output = resolve_output(q.output.as_deref(), &model.output_names()).map_err(invalid)?;
        let fitted = posterior_of(&model, &output)?.model();
        if matches!(
            fitted.spec().kind,
            ModelKind::Independent | ModelKind::Pooled
        ) {
            return Err(CoreError::invalid(
                "output",
                "this model learns no task similarity (kind independent or pooled)",
            ));
        }
        let plot = SimilarityPlot {
            title: if model.shared_features() {
                "task similarity shared by all outputs".to_owned()
            } else {
                format!("task similarity for {output}")
            },
            tasks: fitted.data().task_names().to_vec(),
            matrix: fitted.task_similarity(),
            scale: None,
            size: q.size,
        };
        draw(move || similarity_svg(&plot)).await
    }

    /// The candidates (indices of `rows`) `POST /suggest` picks first for `task`, at most `count`.
    async fn suggested(
        &self,
        id: &str,
        task: &str,
        output: &str,
        rows: &[Vec<f64>],
        count: usize,
    ) -> CoreResult<Vec<usize>> {
        let request = SuggestRequest {
            task: task.to_owned(),
            count: count.min(rows.len()) as i64,
            candidates: Some(rows.to_vec()),
            bounds: None,
            grid: None,
            outputs: Some(vec![output.to_owned()]),
            criterion: SuggestCriterion::IntegratedVariance,
            observations: Vec::new(),
            attributes: serde_json::Map::new(),
        };
        let answer = self.suggester.suggest(id, request).await?;
        Ok(answer.suggestions.iter().map(|s| s.candidate).collect())
    }

    /// The tasks an adapted model was adapted to: those whose rows differ in number from its
    /// parent's (a new task has none there). Empty for a model without a (ready) parent.
    async fn adapted_tasks(&self, id: &str, model: &LoadedModel, output: &str) -> Vec<String> {
        let Ok(view) = self.models.get(id).await else {
            return vec![];
        };
        let Some(parent) = view.parent else {
            return vec![];
        };
        let Ok(parent) = self.predictor.model(&parent).await else {
            return vec![];
        };
        let (Ok(child), Ok(parent)) = (output_data(model, output), output_data(&parent, output))
        else {
            return vec![];
        };
        let before: HashMap<&str, usize> = parent
            .task_names()
            .iter()
            .map(String::as_str)
            .zip(parent.rows_per_task())
            .collect();
        child
            .task_names()
            .iter()
            .zip(child.rows_per_task())
            .filter(|(name, rows)| before.get(name.as_str()) != Some(rows))
            .map(|(name, _)| name.clone())
            .collect()
    }
}
