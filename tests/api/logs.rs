//! Log lines written to a file: text without terminal colour codes.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::helpers::{binary, temp_db};

#[test]
fn text_logs_written_to_a_file_carry_no_colour_codes() {
    let (dir, db_url) = temp_db();
    let path = dir.path().join("worker.log");
    let log = std::fs::File::create(&path).unwrap();
    let mut child = Command::new(binary())
        .args([
            "worker",
            "--database-url",
            &db_url,
            "--workers",
            "1",
            "--log-format",
            "text",
        ])
        .env("RUST_LOG", "info")
        .env_remove("NO_COLOR")
        .stdout(Stdio::from(log))
        .stderr(Stdio::null())
        .spawn()
        .expect("spawning mtgp worker");
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut text = String::new();
    while Instant::now() < deadline && !text.contains("working") {
        std::thread::sleep(Duration::from_millis(50));
        text = std::fs::read_to_string(&path).unwrap_or_default();
    }
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let _ = child.wait();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("working"), "no start-up line in {text:?}");
    assert!(text.contains("INFO"), "{text:?}");
    assert!(
        !text.contains('\u{1b}'),
        "colour codes in a log file: {text:?}"
    );
}
