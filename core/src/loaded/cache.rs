//! A least-recently-used cache of loaded models bounded by their bytes
//! (`Posterior::memory_bytes`); concurrent misses of one model load it once.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use hashlink::LruCache;
use tokio::sync::OnceCell;

use super::LoadedModel;

struct Entries {
    lru: LruCache<String, Arc<LoadedModel>>,
    bytes: usize,
}

/// The cache.
pub struct ModelCache {
    budget: usize,
    entries: Mutex<Entries>,
    loading: Mutex<HashMap<String, Arc<OnceCell<Arc<LoadedModel>>>>>,
}

impl ModelCache {
    /// A cache holding at most `budget` bytes of factors (the most recent model is always kept).
    pub fn new(budget: usize) -> Self {
        Self {
            budget,
            entries: Mutex::new(Entries {
                lru: LruCache::new_unbounded(),
                bytes: 0,
            }),
            loading: Mutex::default(),
        }
    }

    /// The cached model `id`, marking it recently used.
    pub fn get(&self, id: &str) -> Option<Arc<LoadedModel>> {
        let mut e = self.entries.lock().ok()?;
        // The most recently used one (a service predicting one model) is read without relinking
        // the list, which would write its neighbours' links on every request.
        if let Some((recent, model)) = e.lru.iter().next_back()
            && recent == id
        {
            return Some(model.clone());
        }
        e.lru.get(id).cloned()
    }

    /// Whether model `id` is cached (not marking it used).
    pub fn contains(&self, id: &str) -> bool {
        self.entries
            .lock()
            .map(|e| e.lru.contains_key(id))
            .unwrap_or(false)
    }

    /// Bytes of the cached models.
    pub fn bytes(&self) -> usize {
        self.entries.lock().map(|e| e.bytes).unwrap_or(0)
    }

    /// The budget in bytes.
    pub fn budget(&self) -> usize {
        self.budget
    }

    /// Adds a model, evicting the least recently used ones beyond the budget.
    pub fn insert(&self, model: Arc<LoadedModel>) {
        let Ok(mut e) = self.entries.lock() else {
            return;
        };
        let size = model.memory_bytes();
        if let Some(old) = e.lru.insert(model.id().to_owned(), model) {
            e.bytes -= old.memory_bytes();
        }
        e.bytes += size;
        while e.bytes > self.budget && e.lru.len() > 1 {
            match e.lru.remove_lru() {
                Some((id, evicted)) => {
                    e.bytes -= evicted.memory_bytes();
                    tracing::debug!(model_id = %id, "evicted from the model cache");
                }
                None => break,
            }
        }
        metrics::gauge!("mtgp_models_cached").set(e.lru.len() as f64);
    }

    /// Drops a model (deleted).
    pub fn remove(&self, id: &str) {
        if let Ok(mut e) = self.entries.lock() {
            if let Some(old) = e.lru.remove(id) {
                e.bytes -= old.memory_bytes();
            }
            metrics::gauge!("mtgp_models_cached").set(e.lru.len() as f64);
        }
    }

    /// The ids of the cached models (not marking them used).
    pub fn ids(&self) -> Vec<String> {
        self.entries
            .lock()
            .map(|e| e.lru.iter().map(|(id, _)| id.clone()).collect())
            .unwrap_or_default()
    }

    /// Number of cached models.
    pub fn len(&self) -> usize {
        self.entries.lock().map(|e| e.lru.len()).unwrap_or(0)
    }

    /// The cached model `id`, or `load` it once (concurrent callers wait for the same load).
    pub async fn get_or_load<F, Fut, E>(&self, id: &str, load: F) -> Result<Arc<LoadedModel>, E>
    where
        F: FnOnce() -> Fut,
        Fut: Future<Output = Result<LoadedModel, E>>,
    {
        if let Some(m) = self.get(id) {
            return Ok(m);
        }
        // Boxed: a load's future (the store's queries) would otherwise sit in every prediction's
        // future, cached or not, which the HTTP layers move on each call (docs/performance.md).
        Box::pin(self.load_once(id, load)).await
    }

    /// Loads model `id` with `load`, once however many callers ask at the same time.
    async fn load_once<F, Fut, E>(&self, id: &str, load: F) -> Result<Arc<LoadedModel>, E>
    where
        F: FnOnce() -> Fut,
        Fut: Future<Output = Result<LoadedModel, E>>,
    {
        let cell = {
            let mut loading = self.loading.lock().unwrap_or_else(|p| p.into_inner());
            loading.entry(id.to_owned()).or_default().clone()
        };
        let result = cell
            .get_or_try_init(|| async { load().await.map(Arc::new) })
            .await
            .cloned();
        if let Ok(model) = &result {
            self.insert(model.clone());
        }
        if let Ok(mut loading) = self.loading.lock() {
            loading.remove(id);
        }
        result
    }
}

#[cfg(test)]
mod tests {
    use mtgp_gp::{
        FittedModel, Hyperparameters, ModelHyperparameters, ModelKind, ModelSpec, TrainingData,
    };

    use super::super::LoadedModel;

    use super::*;

    /// A pooled one-task model on `n` rows.
    fn model(id: &str, n: usize) -> Arc<LoadedModel> {
        let x: Vec<f64> = (0..n).map(|i| i as f64 / n as f64).collect();
        let y: Vec<f64> = x.iter().map(|x| x.sin()).collect();
        let data = TrainingData::new(x, 1, vec![0; n], y, vec!["a".into()], vec![]).unwrap();
        let spec = ModelSpec {
            kind: ModelKind::Pooled,
            ..ModelSpec::default()
        };
        let h = Hyperparameters {
            signal_variance: 1.0,
            lengthscales: vec![0.3],
            noise_variance: 1e-2,
            ..Hyperparameters::default()
        };
        let fitted = FittedModel::new(spec, data, ModelHyperparameters::Shared(h)).unwrap();
        Arc::new(
            LoadedModel::new(
                id.into(),
                None,
                vec!["x".into()],
                None,
                vec![("y".into(), fitted.posterior().unwrap())],
            )
            .unwrap(),
        )
    }

    #[test]
    fn evicts_the_least_recently_used_beyond_the_byte_budget() {
        let (a, b, c) = (model("a", 40), model("b", 40), model("c", 40));
        let size = a.memory_bytes();
        assert_eq!(size, b.memory_bytes());
        let cache = ModelCache::new(2 * size);
        cache.insert(a);
        cache.insert(b);
        assert!(cache.get("a").is_some()); // a is now the most recent
        assert!(cache.get("a").is_some()); // and stays so, read without relinking
        cache.insert(c);
        assert_eq!(cache.len(), 2);
        assert!(cache.get("b").is_none());
        assert!(cache.get("a").is_some() && cache.get("c").is_some());
        cache.remove("a");
        assert_eq!(cache.len(), 1);
    }

    #[test]
    fn a_model_accounts_for_its_factor_and_the_kept_inverse() {
        let n = 300;
        let bytes = model("a", n).memory_bytes();
        let numbers = n * n + n * n / 2;
        assert!(bytes >= numbers * 8, "{bytes}");
        assert!(bytes < (numbers + 200 * n) * 8, "{bytes}");
    }

    #[test]
    fn keeps_the_newest_model_even_over_budget() {
        let cache = ModelCache::new(1);
        cache.insert(model("a", 10));
        cache.insert(model("b", 10));
        assert_eq!(cache.len(), 1);
        assert!(cache.get("b").is_some());
    }

    #[tokio::test]
    async fn concurrent_misses_load_once() {
        let cache = Arc::new(ModelCache::new(usize::MAX));
        let loads = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let tasks: Vec<_> = (0..8)
            .map(|_| {
                let (cache, loads) = (cache.clone(), loads.clone());
                tokio::spawn(async move {
                    cache
                        .get_or_load("m", || async {
                            loads.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
                            Ok::<_, ()>(Arc::try_unwrap(model("m", 5)).unwrap())
                        })
                        .await
                        .unwrap()
                })
            })
            .collect();
        for t in tasks {
            t.await.unwrap();
        }
        assert_eq!(loads.load(std::sync::atomic::Ordering::SeqCst), 1);
        assert_eq!(cache.len(), 1);
    }
}
