//! The progress stream `GET /v1/models/{id}/events` (`docs/dashboard.md` §2.2), as server-sent
//! events paced by reconnection: each response carries the next change of the model's status,
//! progress or error as one event, waiting for it by polling the store, and asks the client to
//! reconnect at once (`retry`). An `EventSource` does so by itself, sending the last event's id
//! back as `Last-Event-ID`; once it holds the event of a final state the answer is `204`, which
//! tells an `EventSource` to stop (HTML Living Standard, §9.2 server-sent events).

use std::hash::{DefaultHasher, Hash, Hasher};
use std::time::Duration;

use serde_json::{Value, json};

use crate::service::types::ModelView;
use crate::service::{Service, ServiceResult};

/// How often the store is read while waiting for a change.
pub const POLL: Duration = Duration::from_millis(500);
/// Longest a response waits for a change before it answers with a keep-alive comment.
pub const HOLD: Duration = Duration::from_secs(10);
/// The reconnection delay the client is asked for, milliseconds.
pub const RETRY_MS: u64 = 100;

/// One state of a model as an event.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelEvent {
    /// A digest of `data`: equal ids mean nothing changed.
    pub id: String,
    /// `status` for a final state (ready, failed, cancelled), else `progress`.
    pub kind: &'static str,
    /// `{"id", "status", "progress", "error"}`: the fields the page merges into its model.
    pub data: Value,
}

impl ModelEvent {
    /// The event of a model's current state.
    pub fn of(view: &ModelView) -> Self {
        let data = json!({
            "id": view.id,
            "status": view.status,
            "progress": view.progress,
            "error": view.error,
        });
        let text = data.to_string();
        let mut hasher = DefaultHasher::new();
        text.hash(&mut hasher);
        ModelEvent {
            id: format!("{:016x}", hasher.finish()),
            kind: if is_final(&view.status) {
                "status"
            } else {
                "progress"
            },
            data,
        }
    }

    /// Whether this is the last event the model will have.
    pub fn is_final(&self) -> bool {
        self.kind == "status"
    }

    /// The event on the wire: `retry`, `id`, `event` and one `data` line (compact JSON holds no
    /// newline), then the blank line that ends it.
    pub fn to_sse(&self) -> String {
        format!(
            "retry: {RETRY_MS}\nid: {}\nevent: {}\ndata: {}\n\n",
            self.id, self.kind, self.data
        )
    }
}

/// A status after which nothing changes.
pub fn is_final(status: &str) -> bool {
    matches!(status, "ready" | "failed" | "cancelled")
}

/// What one connection to the stream answers.
#[derive(Debug, Clone, PartialEq)]
pub enum NextEvent {
    /// A state the client has not seen.
    Event(ModelEvent),
    /// Nothing changed within [`HOLD`]: a comment, and reconnect.
    KeepAlive,
    /// The client holds the final state: `204`, do not reconnect.
    Done,
}

/// The keep-alive answer on the wire.
pub fn keep_alive_sse() -> String {
    format!("retry: {RETRY_MS}\n: no change\n\n")
}

impl Service {
    /// The next event for a client that last saw `last_event_id`: the current state at once when
    /// it differs (or nothing was seen), else the first change within `hold`, polling every `poll`.
    pub async fn next_model_event(
        &self,
        id: &str,
        last_event_id: Option<&str>,
        poll: Duration,
        hold: Duration,
    ) -> ServiceResult<NextEvent> {
        let deadline = tokio::time::Instant::now() + hold;
        loop {
            let event = ModelEvent::of(&self.model(id).await?);
            if last_event_id != Some(event.id.as_str()) {
                return Ok(NextEvent::Event(event));
            }
            if event.is_final() {
                return Ok(NextEvent::Done);
            }
            if tokio::time::Instant::now() + poll > deadline {
                return Ok(NextEvent::KeepAlive);
            }
            tokio::time::sleep(poll).await;
        }
    }
}

#[cfg(test)]
mod tests {
    use serde_json::{Value, json};

    use super::*;

    fn view(status: &str, progress: Option<Value>) -> ModelView {
        ModelView {
            id: "m1".into(),
            name: None,
            status: status.into(),
            dataset: None,
            parent: None,
            config: json!({}),
            progress,
            error: None,
            training: None,
            created_at: String::new(),
            updated_at: String::new(),
        }
    }

    #[test]
    fn the_id_changes_with_the_state_and_only_with_it() {
        let at = |it: u64| {
            view(
                "training",
                Some(json!({"restart": 1, "restarts": 3, "iteration": it})),
            )
        };
        assert_eq!(ModelEvent::of(&at(4)).id, ModelEvent::of(&at(4)).id);
        assert_ne!(ModelEvent::of(&at(4)).id, ModelEvent::of(&at(5)).id);
        assert_ne!(
            ModelEvent::of(&at(4)).id,
            ModelEvent::of(&view("ready", None)).id
        );
    }

    #[test]
    fn final_states_are_status_events_and_the_rest_progress() {
        for (status, kind) in [
            ("queued", "progress"),
            ("training", "progress"),
            ("ready", "status"),
            ("failed", "status"),
            ("cancelled", "status"),
        ] {
            assert_eq!(ModelEvent::of(&view(status, None)).kind, kind, "{status}");
        }
    }

    #[test]
    fn an_event_is_one_sse_block_whose_data_parses_back() {
        let v = view(
            "training",
            Some(json!({"iteration": 7, "best_objective": -1.5})),
        );
        let e = ModelEvent::of(&v);
        let wire = e.to_sse();
        assert!(wire.ends_with("\n\n") && !wire[..wire.len() - 2].contains("\n\n"));
        let field = |name: &str| {
            wire.lines()
                .find_map(|l| l.strip_prefix(name))
                .map(str::to_owned)
        };
        assert_eq!(field("retry: "), Some(RETRY_MS.to_string()));
        assert_eq!(field("id: "), Some(e.id.clone()));
        assert_eq!(field("event: ").as_deref(), Some("progress"));
        let data: Value = serde_json::from_str(&field("data: ").unwrap()).unwrap();
        assert_eq!(
            data,
            json!({"id": "m1", "status": "training",
            "progress": {"iteration": 7, "best_objective": -1.5}, "error": null})
        );
        assert!(!keep_alive_sse().contains("data:"));
    }
}
