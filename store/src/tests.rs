//! Every query, on a fresh database of each backend: in-memory SQLite, and a scratch PostgreSQL
//! database when `MTGP_TEST_POSTGRES_URL` names a server.

use serde_json::Map;

use super::jobs::{ClaimedJob, Completion, MAX_ATTEMPTS};
use super::models::{ModelOutput, NewModel};
use super::observations::{NewObservation, NewTaskRow};
use super::{JobState, ModelStatus, Store, StoreError, now_millis};

fn cols(names: &[&str]) -> Vec<String> {
    names.iter().map(|s| s.to_string()).collect()
}

async fn dataset_with_rows(store: &Store, rows: usize) -> String {
    let d = store
        .create_dataset("bha", &cols(&["p1", "c4"]), None, None)
        .await
        .unwrap();
    let tasks = [NewTaskRow {
        name: "0g".into(),
        attributes: Map::new(),
    }];
    let rows: Vec<NewObservation> = (0..rows)
        .map(|i| NewObservation {
            task: "0g".into(),
            values: vec![Some(i as f64), Some(2.0 * i as f64)],
        })
        .collect();
    store
        .insert_observations(&d.id, &tasks, &rows, None)
        .await
        .unwrap();
    d.id
}

/// A dataset of 3 rows with model `id` of `outputs` queued on it; the dataset's id.
async fn queued_model(store: &Store, id: &str, outputs: &[&str]) -> String {
    let ds = dataset_with_rows(store, 3).await;
    store
        .create_model(&model(id, &ds, outputs), &[], &[], None, None)
        .await
        .unwrap();
    ds
}

/// What a worker stores for `job`'s output, with `report`.
fn output(job: &ClaimedJob, report: &str) -> ModelOutput {
    ModelOutput {
        output: job.output.clone(),
        fitted: "{}".into(),
        report: report.into(),
    }
}

fn model(id: &str, dataset_id: &str, outputs: &[&str]) -> NewModel {
    NewModel {
        id: id.into(),
        name: None,
        dataset_id: Some(dataset_id.into()),
        parent_id: None,
        config: "{}".into(),
        snapshot: "{}".into(),
        outputs: cols(outputs),
    }
}

async fn datasets_are_found_by_id_or_name_and_names_are_unique(store: Store) {
    let d = store
        .create_dataset("bha", &cols(&["p1", "c4"]), Some("x"), None)
        .await
        .unwrap();
    assert_eq!(store.dataset("bha").await.unwrap().id, d.id);
    assert_eq!(store.dataset(&d.id).await.unwrap().name, "bha");
    assert!(matches!(
        store.create_dataset("bha", &cols(&["a"]), None, None).await,
        Err(StoreError::Conflict(_))
    ));
    assert!(matches!(
        store.dataset("nope").await,
        Err(StoreError::NotFound(_))
    ));
    store.delete_dataset(&d.id).await.unwrap();
    assert!(store.datasets().await.unwrap().is_empty());
}

async fn uploads_are_all_or_nothing_and_pages_follow_the_cursor(store: Store) {
    let id = dataset_with_rows(&store, 450).await;
    let d = store.dataset(&id).await.unwrap();
    assert_eq!((d.task_count, d.observation_count), (1, 450));
    // The second row names a task that does not exist: nothing of the batch is stored.
    let bad = [
        NewObservation {
            task: "0g".into(),
            values: vec![Some(1.0), Some(2.0)],
        },
        NewObservation {
            task: "999g".into(),
            values: vec![Some(1.0), Some(2.0)],
        },
    ];
    let tasks = [NewTaskRow {
        name: "5g".into(),
        attributes: Map::new(),
    }];
    assert!(
        store
            .insert_observations(&id, &tasks, &bad, None)
            .await
            .is_err()
    );
    let d = store.dataset(&id).await.unwrap();
    assert_eq!((d.task_count, d.observation_count), (1, 450));

    let mut after = 0;
    let mut seen = Vec::new();
    loop {
        let page = store
            .observations_page(&id, Some("0g"), after, 200)
            .await
            .unwrap();
        let Some(last) = page.last() else { break };
        after = last.id;
        seen.extend(page.into_iter().map(|o| o.values[0]));
    }
    assert_eq!(seen, (0..450).map(|i| Some(i as f64)).collect::<Vec<_>>());
}

async fn a_row_without_some_values_reads_back_as_it_was_written(store: Store) {
    let id = dataset_with_rows(&store, 1).await;
    let partial = [NewObservation {
        task: "0g".into(),
        values: vec![Some(-0.0), None],
    }];
    store
        .insert_observations(&id, &[], &partial, None)
        .await
        .unwrap();
    let rows = store.all_observations(&id).await.unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1].values, partial[0].values);
    assert!(rows[1].values[0].unwrap().is_sign_negative());
}

async fn a_model_becomes_ready_when_its_last_output_is_fitted(store: Store) {
    let ds = queued_model(&store, "m", &["c1", "c4"]).await;
    let lease = now_millis() + 60_000;
    let a = store.claim_job("w", lease).await.unwrap().unwrap();
    let b = store.claim_job("w", lease).await.unwrap().unwrap();
    assert!(store.claim_job("w", lease).await.unwrap().is_none());
    assert_eq!(
        store.model("m").await.unwrap().status,
        ModelStatus::Training
    );
    assert!(
        store
            .heartbeat(&a, lease, Some("{\"iteration\":3}"))
            .await
            .unwrap()
    );
    let other = ClaimedJob {
        owner: "other".into(),
        ..a.clone()
    };
    assert!(!store.heartbeat(&other, lease, None).await.unwrap());
    assert_eq!(
        store
            .complete_job(&a, &[output(&a, "{\"n\":3}")])
            .await
            .unwrap(),
        Completion::Partial
    );
    assert!(store.ready_models_since("").await.unwrap().is_empty());
    assert_eq!(
        store
            .complete_job(&b, &[output(&b, "{\"n\":3}")])
            .await
            .unwrap(),
        Completion::Ready
    );
    let m = store.model("m").await.unwrap();
    assert_eq!(m.status, ModelStatus::Ready);
    let training: serde_json::Value = serde_json::from_str(&m.training.unwrap()).unwrap();
    assert_eq!(training["outputs"]["c4"]["n"], 3);
    assert_eq!(store.model_outputs("m").await.unwrap().len(), 2);
    // The model is listed as ready from the time it became so, not before.
    let became = m.updated_at.clone();
    assert_eq!(
        store.ready_models_since("").await.unwrap(),
        [("m".to_owned(), became.clone())]
    );
    assert_eq!(store.ready_models_since(&became).await.unwrap().len(), 1);
    let later = format!("{became}~");
    assert!(store.ready_models_since(&later).await.unwrap().is_empty());
    // Training models block deleting their dataset; ready ones do not.
    store.delete_dataset(&ds).await.unwrap();
    assert_eq!(store.model("m").await.unwrap().dataset_id, None);
}

async fn expired_leases_are_requeued_until_the_attempts_run_out(store: Store) {
    let ds = queued_model(&store, "m", &["c4"]).await;
    for attempt in 1..=MAX_ATTEMPTS {
        let job = store.claim_job("w", 1000).await.unwrap().unwrap();
        assert_eq!(job.attempts, attempt);
        assert!(matches!(
            store.delete_dataset(&ds).await,
            Err(StoreError::Conflict(_))
        ));
        store.requeue_expired(2000).await.unwrap();
    }
    assert!(store.claim_job("w", 1000).await.unwrap().is_none());
    let m = store.model("m").await.unwrap();
    assert_eq!(m.status, ModelStatus::Failed);
    assert!(m.error.unwrap().contains("interrupted"));
}

async fn cancel_stops_heartbeats_and_release_gives_the_attempt_back(store: Store) {
    queued_model(&store, "m", &["c4"]).await;
    let job = store
        .claim_job("w", now_millis() + 60_000)
        .await
        .unwrap()
        .unwrap();
    let someone_else = ClaimedJob {
        owner: "someone else".into(),
        ..job.clone()
    };
    store.release_job(&someone_else).await.unwrap();
    assert!(
        store
            .claim_job("w", now_millis() + 60_000)
            .await
            .unwrap()
            .is_none()
    );
    store.release_job(&job).await.unwrap();
    let again = store
        .claim_job("w", now_millis() + 60_000)
        .await
        .unwrap()
        .unwrap();
    assert_eq!((again.id, again.attempts), (job.id, 1));
    store.cancel_model("m").await.unwrap();
    assert!(
        !store
            .heartbeat(&again, now_millis() + 60_000, None)
            .await
            .unwrap()
    );
    assert_eq!(
        store
            .complete_job(&again, &[output(&again, "{}")])
            .await
            .unwrap(),
        Completion::Dropped
    );
    assert!(matches!(
        store.model_outputs("m").await.unwrap().as_slice(),
        []
    ));
    store.delete_model("m").await.unwrap();
    assert!(matches!(
        store.model("m").await,
        Err(StoreError::NotFound(_))
    ));
}

async fn a_failed_job_fails_its_model_and_cancels_its_siblings(store: Store) {
    queued_model(&store, "m", &["c1", "c4"]).await;
    let job = store
        .claim_job("w", now_millis() + 60_000)
        .await
        .unwrap()
        .unwrap();
    store.fail_job(&job, "boom").await.unwrap();
    let m = store.model("m").await.unwrap();
    assert_eq!(m.status, ModelStatus::Failed);
    assert_eq!(
        m.error.as_deref(),
        Some(format!("output {}: boom", job.output).as_str())
    );
    let states: Vec<JobState> = store
        .jobs_of("m")
        .await
        .unwrap()
        .into_iter()
        .map(|j| j.state)
        .collect();
    assert_eq!(states, [JobState::Failed, JobState::Cancelled]);
}

async fn a_dead_workers_job_of_a_cancelled_model_is_not_requeued(store: Store) {
    queued_model(&store, "m", &["c4"]).await;
    store.claim_job("w", 1000).await.unwrap().unwrap();
    store.cancel_model("m").await.unwrap();
    assert_eq!(store.requeue_expired(2000).await.unwrap(), 0);
    let states: Vec<JobState> = store
        .jobs_of("m")
        .await
        .unwrap()
        .into_iter()
        .map(|j| j.state)
        .collect();
    assert_eq!(states, [JobState::Cancelled]);
}

async fn a_dead_owners_jobs_are_requeued_whatever_their_lease(store: Store) {
    queued_model(&store, "m", &["c4", "p1"]).await;
    let far = now_millis() + 3_600_000;
    let old = store.claim_job("old", far).await.unwrap().unwrap();
    let mine = store.claim_job("me", far).await.unwrap().unwrap();
    // Neither lease has run out: the expiry sweep leaves both alone.
    assert_eq!(store.requeue_expired(now_millis()).await.unwrap(), 0);
    assert_eq!(store.running_owners().await.unwrap(), ["me", "old"]);
    assert_eq!(store.requeue_owner("old").await.unwrap(), 1);
    assert_eq!(store.running_owners().await.unwrap(), ["me"]);
    let jobs = store.jobs_of("m").await.unwrap();
    let state = |output: &str| {
        let j = jobs.iter().find(|j| j.output == output).unwrap();
        (j.state, j.attempts)
    };
    assert_eq!(state(&old.output), (JobState::Queued, 1));
    assert_eq!(state(&mine.output), (JobState::Running, 1));
    // The interrupted claim counts: the job comes back as its second attempt.
    let again = store.claim_job("me", far).await.unwrap().unwrap();
    assert_eq!((again.id, again.attempts), (old.id, 2));
    assert!(store.heartbeat(&mine, far, None).await.unwrap());
}

async fn dead_owners_jobs_fail_once_their_attempts_run_out(store: Store) {
    queued_model(&store, "m", &["c4"]).await;
    let far = now_millis() + 3_600_000;
    for attempt in 1..=MAX_ATTEMPTS {
        let job = store
            .claim_job(&format!("run{attempt}"), far)
            .await
            .unwrap()
            .unwrap();
        assert_eq!(job.attempts, attempt);
        let requeued = store.requeue_owner(&format!("run{attempt}")).await.unwrap();
        assert_eq!(requeued, u64::from(attempt < MAX_ATTEMPTS));
    }
    let m = store.model("m").await.unwrap();
    assert_eq!(m.status, ModelStatus::Failed);
    assert!(m.error.unwrap().contains("interrupted"));
}

/// Switching a fresh file to WAL fails at once, without waiting, for every opener but one; before
/// `connect` retried that, three runs of these 100 rounds in four lost an opener to "database is locked".
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn processes_opening_a_fresh_file_at_once_all_find_it_migrated() {
    for _round in 0..100 {
        let dir = tempfile::tempdir().unwrap();
        let url = format!("sqlite://{}", dir.path().join("fresh.db").display());
        let opening: Vec<_> = (0..4)
            .map(|_| {
                let url = url.clone();
                tokio::spawn(async move { Store::connect(&url).await })
            })
            .collect();
        for o in opening {
            let store = o
                .await
                .unwrap()
                .expect("every opener migrates or finds it migrated");
            assert!(store.datasets().await.unwrap().is_empty());
            store.close().await;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replicas_opening_a_fresh_postgres_database_at_once_all_find_it_migrated() {
    for _round in 0..5 {
        let Some(db) = crate::scratch::ScratchDatabase::from_env().await else {
            return;
        };
        let opening: Vec<_> = (0..4)
            .map(|_| {
                let url = db.url().to_owned();
                tokio::spawn(async move { Store::connect(&url).await })
            })
            .collect();
        for o in opening {
            let store = o
                .await
                .unwrap()
                .expect("every replica migrates or finds it migrated");
            assert_eq!(store.backend(), crate::Backend::Postgres);
            assert!(store.datasets().await.unwrap().is_empty());
            store.close().await;
        }
    }
}

#[tokio::test]
async fn an_unreachable_server_is_unavailable_and_named_without_its_password() {
    // Port 1 on localhost: nothing listens there, the connection is refused at once.
    let err = Store::connect("postgres://mtgp:s3cret@127.0.0.1:1/mtgp")
        .await
        .unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, StoreError::Unavailable(_)), "{message}");
    assert!(
        message.contains("postgres://mtgp:****@127.0.0.1:1/mtgp") && !message.contains("s3cret"),
        "{message}"
    );
}

async fn two_uploads_that_create_the_same_new_task_both_land_on_one_task(store: Store) {
    let id = dataset_with_rows(&store, 2).await;
    let new_task = [NewTaskRow {
        name: "430g".into(),
        attributes: Map::new(),
    }];
    let rows = |v: f64| {
        vec![NewObservation {
            task: "430g".into(),
            values: vec![Some(v), Some(v)],
        }]
    };
    // Each upload found the task missing before its transaction began.
    for v in [1.0, 2.0] {
        assert_eq!(
            store
                .insert_observations(&id, &new_task, &rows(v), None)
                .await
                .unwrap(),
            1
        );
    }
    let tasks = store.tasks(&id).await.unwrap();
    let names: Vec<(&str, i64)> = tasks
        .iter()
        .map(|t| (t.name.as_str(), t.observation_count))
        .collect();
    assert_eq!(names, [("0g", 2), ("430g", 2)]);
    // Creating it by name is still a conflict.
    assert!(matches!(
        store.create_task(&id, "430g", &Map::new(), None).await,
        Err(StoreError::Conflict(_))
    ));
}

async fn a_kept_key_is_written_with_its_write_and_a_second_use_rolls_that_write_back(store: Store) {
    use super::idempotency::KeptWrite;
    let ds = dataset_with_rows(&store, 0).await;
    let kept = KeptWrite {
        key: "k1".into(),
        fingerprint: "f1".into(),
        status: 201,
    };
    let row = |i: usize| NewObservation {
        task: "0g".into(),
        values: vec![Some(i as f64), Some(1.0)],
    };
    assert!(store.kept_answer("k1").await.unwrap().is_none());
    let n = store
        .insert_observations(&ds, &[], &[row(1), row(2)], Some(&kept))
        .await
        .unwrap();
    assert_eq!(n, 2);
    let answer = store.kept_answer("k1").await.unwrap().unwrap();
    assert_eq!(
        (
            answer.fingerprint.as_str(),
            answer.status,
            answer.resource.as_str()
        ),
        ("f1", 201, "2")
    );
    // Committed without its answer (a crash right after the commit), then answered.
    assert_eq!(answer.body, None);
    store.keep_answer("k1", "{\"inserted\":2}").await.unwrap();
    assert_eq!(
        store
            .kept_answer("k1")
            .await
            .unwrap()
            .unwrap()
            .body
            .as_deref(),
        Some("{\"inserted\":2}")
    );
    // The same key again (a concurrent retry): a conflict, and its rows are not stored.
    assert!(matches!(
        store
            .insert_observations(&ds, &[], &[row(3)], Some(&kept))
            .await,
        Err(StoreError::Conflict(_))
    ));
    assert_eq!(store.all_observations(&ds).await.unwrap().len(), 2);
    // Every storing write keeps its key in its own transaction.
    let other = |key: &str| KeptWrite {
        key: key.into(),
        fingerprint: "f".into(),
        status: 201,
    };
    let d = store
        .create_dataset("kept", &cols(&["a"]), None, Some(&other("k2")))
        .await
        .unwrap();
    assert_eq!(
        store.kept_answer("k2").await.unwrap().unwrap().resource,
        d.id
    );
    assert!(
        store
            .create_dataset("kept-again", &cols(&["a"]), None, Some(&other("k2")))
            .await
            .is_err()
    );
    assert!(store.dataset("kept-again").await.is_err());
    let t = store
        .create_task(&d.id, "t", &Map::new(), Some(&other("k3")))
        .await
        .unwrap();
    assert_eq!(
        store.kept_answer("k3").await.unwrap().unwrap().resource,
        format!("{}/{}", d.id, t.id)
    );
    store
        .create_model(
            &model("m1", &d.id, &["a"]),
            &[],
            &[],
            Some(&other("k4")),
            None,
        )
        .await
        .unwrap();
    assert!(
        store
            .create_model(
                &model("m2", &d.id, &["a"]),
                &[],
                &[],
                Some(&other("k4")),
                None
            )
            .await
            .is_err()
    );
    assert!(store.model("m2").await.is_err());
    // Deleting what a write made forgets its key (a dataset's, its tasks' too); others stay.
    store.cancel_model("m1").await.unwrap();
    store.delete_model("m1").await.unwrap();
    assert!(store.kept_answer("k4").await.unwrap().is_none());
    store.delete_dataset(&d.id).await.unwrap();
    assert!(store.kept_answer("k2").await.unwrap().is_none());
    assert!(store.kept_answer("k3").await.unwrap().is_none());
    assert!(store.kept_answer("k1").await.unwrap().is_some());
}

async fn tokens_are_found_by_hash_until_revoked(store: Store) {
    let a = store.insert_token(Some("ci"), "write", "aa").await.unwrap();
    let b = store.insert_token(None, "read", "bb").await.unwrap();
    assert_eq!(a.scope, "write");
    assert_eq!(b.name, None);
    // A second token may have no name; a name is unique.
    store.insert_token(None, "read", "cc").await.unwrap();
    assert!(matches!(
        store.insert_token(Some("ci"), "read", "dd").await,
        Err(StoreError::Conflict(_))
    ));
    // An unknown scope is refused by the table itself.
    assert!(store.insert_token(None, "admin", "ee").await.is_err());

    let found = store.active_token("aa").await.unwrap().unwrap();
    assert_eq!(
        (found.id.as_str(), found.scope.as_str()),
        (a.id.as_str(), "write")
    );
    assert_eq!(store.active_token("zz").await.unwrap(), None);

    let revoked = store.revoke_token("ci").await.unwrap();
    assert_eq!(revoked.id, a.id);
    assert!(revoked.revoked_at.is_some());
    assert_eq!(store.active_token("aa").await.unwrap(), None);
    assert!(matches!(
        store.revoke_token(&a.id).await,
        Err(StoreError::Conflict(_))
    ));
    assert!(matches!(
        store.revoke_token("nope").await,
        Err(StoreError::NotFound(_))
    ));
    // By id works too.
    store.revoke_token(&b.id).await.unwrap();

    assert_eq!(store.active_token_count().await.unwrap(), 1);
    let listed = store.list_tokens().await.unwrap();
    assert_eq!(listed.len(), 3);
    let revoked_count = listed.iter().filter(|t| t.revoked_at.is_some()).count();
    assert_eq!(revoked_count, 2);
}

async fn a_claim_lost_to_an_expired_lease_cannot_write_and_the_history_shows_one_holder_at_a_time(
    store: Store,
) {
    queued_model(&store, "m", &["c4"]).await;
    // "a" stalls past its lease; the job goes back to the queue and "b" takes it.
    let a = store.claim_job("a", 1000).await.unwrap().unwrap();
    assert_eq!(store.requeue_expired(2000).await.unwrap(), 1);
    let far = now_millis() + 60_000;
    let b = store.claim_job("b", far).await.unwrap().unwrap();
    assert_eq!((b.id, b.attempts), (a.id, 2));
    // Every write of the old claim is refused and changes nothing.
    assert!(!store.heartbeat(&a, far, Some("{}")).await.unwrap());
    assert_eq!(
        store.complete_job(&a, &[output(&a, "{}")]).await.unwrap(),
        Completion::Lost
    );
    assert!(!store.fail_job(&a, "late").await.unwrap());
    store.cancel_job(&a).await.unwrap();
    store.release_job(&a).await.unwrap();
    // So is a stale attempt of the very owner that holds the job now.
    let stale_b = ClaimedJob {
        attempts: 1,
        ..b.clone()
    };
    assert_eq!(
        store
            .complete_job(&stale_b, &[output(&stale_b, "{}")])
            .await
            .unwrap(),
        Completion::Lost
    );
    assert_eq!(
        store.model("m").await.unwrap().status,
        ModelStatus::Training
    );
    let jobs = store.jobs_of("m").await.unwrap();
    assert_eq!((jobs[0].state, jobs[0].attempts), (JobState::Running, 2));
    assert!(store.heartbeat(&b, far, None).await.unwrap());
    assert_eq!(
        store.complete_job(&b, &[output(&b, "{}")]).await.unwrap(),
        Completion::Ready
    );
    let history: Vec<(i64, String, String)> = store
        .job_events()
        .await
        .unwrap()
        .into_iter()
        .map(|e| (e.attempt, e.owner, e.event))
        .collect();
    let expected = [
        (1, "a", "claimed"),
        (1, "a", "expired"),
        (2, "b", "claimed"),
        (2, "b", "succeeded"),
    ]
    .map(|(n, o, e)| (n, o.to_owned(), e.to_owned()));
    assert_eq!(history, expected);
}

async fn an_old_claim_never_touches_a_new_job_that_took_its_id(store: Store) {
    let ds = queued_model(&store, "m1", &["c4"]).await;
    let far = now_millis() + 60_000;
    let old = store.claim_job("w", far).await.unwrap().unwrap();
    store.cancel_model("m1").await.unwrap();
    store.delete_model("m1").await.unwrap();
    // SQLite may hand the deleted job's id to the next job; the same process claims it.
    store
        .create_model(&model("m2", &ds, &["c4"]), &[], &[], None, None)
        .await
        .unwrap();
    let new = store.claim_job("w", far).await.unwrap().unwrap();
    assert_eq!((new.owner.as_str(), new.attempts), ("w", 1));
    if store.backend() == crate::Backend::Sqlite {
        assert_eq!(
            new.id, old.id,
            "the id was not reused; this test shows nothing"
        );
    }
    assert!(!store.heartbeat(&old, far, None).await.unwrap());
    store.cancel_job(&old).await.unwrap();
    assert_eq!(
        store
            .complete_job(&old, &[output(&old, "{}")])
            .await
            .unwrap(),
        Completion::Lost
    );
    let jobs = store.jobs_of("m2").await.unwrap();
    assert_eq!(jobs[0].state, JobState::Running);
    assert_eq!(
        store
            .complete_job(&new, &[output(&new, "{}")])
            .await
            .unwrap(),
        Completion::Ready
    );
}

async fn a_completion_retried_after_its_commit_finds_its_own_success(store: Store) {
    queued_model(&store, "m", &["c1", "c4"]).await;
    let far = now_millis() + 60_000;
    let a = store.claim_job("w", far).await.unwrap().unwrap();
    let b = store.claim_job("w", far).await.unwrap().unwrap();
    assert_eq!(
        store.complete_job(&a, &[output(&a, "{}")]).await.unwrap(),
        Completion::Partial
    );
    assert_eq!(
        store.complete_job(&a, &[output(&a, "{}")]).await.unwrap(),
        Completion::Partial
    );
    assert_eq!(
        store.complete_job(&b, &[output(&b, "{}")]).await.unwrap(),
        Completion::Ready
    );
    assert_eq!(
        store.complete_job(&b, &[output(&b, "{}")]).await.unwrap(),
        Completion::Ready
    );
    let succeeded = store
        .job_events()
        .await
        .unwrap()
        .iter()
        .filter(|e| e.event == "succeeded")
        .count();
    assert_eq!(succeeded, 2);
}

async fn concurrent_creations_never_exceed_the_training_cap(store: Store) {
    let ds = dataset_with_rows(&store, 3).await;
    let creating: Vec<_> = (0..8)
        .map(|i| {
            let store = store.clone();
            let ds = ds.clone();
            tokio::spawn(async move {
                store
                    .create_model(
                        &model(&format!("m{i}"), &ds, &["c4"]),
                        &[],
                        &[],
                        None,
                        Some(3),
                    )
                    .await
            })
        })
        .collect();
    let mut stored = 0;
    for c in creating {
        match c.await.unwrap() {
            Ok(()) => stored += 1,
            Err(StoreError::AtCapacity { busy }) => assert_eq!(busy, 3),
            Err(e) => panic!("{e}"),
        }
    }
    assert_eq!(stored, 3);
    assert_eq!(store.models().await.unwrap().len(), 3);
}

#[tokio::test]
async fn on_postgres_idle_workers_are_notified_of_every_queued_job() {
    let Some(db) = crate::scratch::ScratchDatabase::from_env().await else {
        return;
    };
    let store = Store::connect(db.url()).await.unwrap();
    let mut wakeups = store.job_wakeups().await.unwrap().expect("a listener");
    // A liveness bound, not a timing claim: a missed notification would hang here.
    async fn next(
        w: &mut crate::JobWakeups,
    ) -> Result<Result<(), StoreError>, tokio::time::error::Elapsed> {
        tokio::time::timeout(std::time::Duration::from_secs(30), w.next()).await
    }
    queued_model(&store, "m", &["c4"]).await;
    next(&mut wakeups).await.expect("queued").unwrap();
    let job = store.claim_job("w", 1000).await.unwrap().unwrap();
    assert_eq!(store.requeue_expired(2000).await.unwrap(), 1);
    next(&mut wakeups).await.expect("requeued").unwrap();
    let again = store
        .claim_job("w", now_millis() + 60_000)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(again.id, job.id);
    store.release_job(&again).await.unwrap();
    next(&mut wakeups).await.expect("released").unwrap();
    // SQLite has no channel: its workers are woken by the process that queues.
    assert!(
        Store::in_memory()
            .await
            .unwrap()
            .job_wakeups()
            .await
            .unwrap()
            .is_none()
    );
    // The listener holds one of the pool's connections until it is dropped.
    drop(wakeups);
    store.close().await;
}

/// Runs each test once on a fresh in-memory SQLite database and once on a fresh PostgreSQL
/// database (dropped afterwards; skipped, with a note, without a server).
macro_rules! on_both_backends {
    ($($name:ident),* $(,)?) => {
        $(mod $name {
            #[tokio::test]
            async fn sqlite() {
                super::$name(crate::Store::in_memory().await.unwrap()).await
            }

            #[tokio::test]
            async fn postgres() {
                let Some(db) = crate::scratch::ScratchDatabase::from_env().await else {
                    return;
                };
                let store = crate::Store::connect(db.url()).await.unwrap();
                super::$name(store.clone()).await;
                store.close().await;
            }
        })*
    };
}

on_both_backends!(
    datasets_are_found_by_id_or_name_and_names_are_unique,
    uploads_are_all_or_nothing_and_pages_follow_the_cursor,
    a_row_without_some_values_reads_back_as_it_was_written,
    a_model_becomes_ready_when_its_last_output_is_fitted,
    expired_leases_are_requeued_until_the_attempts_run_out,
    cancel_stops_heartbeats_and_release_gives_the_attempt_back,
    a_failed_job_fails_its_model_and_cancels_its_siblings,
    a_dead_workers_job_of_a_cancelled_model_is_not_requeued,
    a_dead_owners_jobs_are_requeued_whatever_their_lease,
    dead_owners_jobs_fail_once_their_attempts_run_out,
    two_uploads_that_create_the_same_new_task_both_land_on_one_task,
    tokens_are_found_by_hash_until_revoked,
    a_kept_key_is_written_with_its_write_and_a_second_use_rolls_that_write_back,
    a_claim_lost_to_an_expired_lease_cannot_write_and_the_history_shows_one_holder_at_a_time,
    an_old_claim_never_touches_a_new_job_that_took_its_id,
    a_completion_retried_after_its_commit_finds_its_own_success,
    concurrent_creations_never_exceed_the_training_cap,
);
