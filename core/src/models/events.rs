//! The changes of a model's state, one at a time: what the progress stream
//! `GET /v1/models/{id}/events` (`docs/dashboard.md` §2.2) sends as server-sent events. A client
//! that last saw one state gets the next one as soon as it differs, waiting for it by polling the
//! store.

use std::hash::{DefaultHasher, Hash, Hasher};
use std::time::Duration;

use serde_json::{Value, json};

use super::Models;
use super::views::ModelView;
use crate::CoreResult;

/// How often the store is read while waiting for a change.
pub const POLL: Duration = Duration::from_millis(500);
/// Longest a response waits for a change before it answers with a keep-alive comment.
pub const HOLD: Duration = Duration::from_secs(10);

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
            kind: if view.status.is_final() {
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

impl Models {
    /// The next event for a client that last saw `last_event_id`: the current state at once when
    /// it differs (or nothing was seen), else the first change within `hold`, polling every `poll`.
    pub async fn next_event(
        &self,
        id: &str,
        last_event_id: Option<&str>,
        poll: Duration,
        hold: Duration,
    ) -> CoreResult<NextEvent> {
        let deadline = tokio::time::Instant::now() + hold;
        loop {
            let event = ModelEvent::of(&self.get(id).await?);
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
            status: status.parse().unwrap(),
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
}
