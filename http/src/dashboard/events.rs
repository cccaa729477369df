//! The progress stream `GET /v1/models/{id}/events` (`docs/dashboard.md` §2.2) on the wire, as
//! server-sent events paced by reconnection: each response carries the next change of the
//! model's status, progress or error as one event, and asks the client to reconnect at once
//! (`retry`). An `EventSource` does so by itself, sending the last event's id back as
//! `Last-Event-ID`; once it holds the event of a final state the answer is `204`, which tells an
//! `EventSource` to stop (HTML Living Standard, §9.2 server-sent events).

use mtgp_core::models::ModelEvent;

/// The reconnection delay the client is asked for, milliseconds.
pub const RETRY_MS: u64 = 100;

/// An event on the wire: `retry`, `id`, `event` and one `data` line (compact JSON holds no
/// newline), then the blank line that ends it.
pub fn to_sse(event: &ModelEvent) -> String {
    format!(
        "retry: {RETRY_MS}\nid: {}\nevent: {}\ndata: {}\n\n",
        event.id, event.kind, event.data
    )
}

/// The keep-alive answer on the wire.
pub fn keep_alive_sse() -> String {
    format!("retry: {RETRY_MS}\n: no change\n\n")
}

#[cfg(test)]
mod tests {
    use serde_json::{Value, json};

    use super::*;

    #[test]
    fn an_event_is_one_sse_block_whose_data_parses_back() {
        // The SSE framing only: which event a model's state makes is core's (and tested there).
        let data = json!({"id": "m1", "status": "training",
            "progress": {"iteration": 7, "best_objective": -1.5}, "error": null});
        let e = ModelEvent {
            id: "5d0c7e7f3a9b2e41".into(),
            kind: "progress",
            data: data.clone(),
        };
        let wire = to_sse(&e);
        assert!(wire.ends_with("\n\n") && !wire[..wire.len() - 2].contains("\n\n"));
        let field = |name: &str| {
            wire.lines()
                .find_map(|l| l.strip_prefix(name))
                .map(str::to_owned)
        };
        assert_eq!(field("retry: "), Some(RETRY_MS.to_string()));
        assert_eq!(field("id: "), Some(e.id.clone()));
        assert_eq!(field("event: ").as_deref(), Some("progress"));
        let parsed: Value = serde_json::from_str(&field("data: ").unwrap()).unwrap();
        assert_eq!(parsed, data);
        assert!(!keep_alive_sse().contains("data:"));
    }
}
