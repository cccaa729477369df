//! The authentication commands as processes: `mtgp serve` refusing an unauthenticated
//! non-loopback address, and `mtgp token` creating, listing and revoking tokens of a live server.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use mtgp_http::{AuthMode, AuthSettings};
use reqwest::Method;

use super::{assert_problem, call, new_dataset};
use crate::helpers::*;

/// `mtgp serve` with `args` on a fresh database and a clean environment plus `env`.
fn serve_command(args: &[&str], env: &[(&str, &str)]) -> (Command, TestDb) {
    let (dir, url) = temp_db();
    let mut cmd = Command::new(binary());
    cmd.env_clear()
        .envs(env.iter().copied())
        .args(["serve", "--workers", "0", "--database-url", &url])
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    (cmd, dir)
}

/// Whether the server logs `listening` (then it is stopped), or its exit status and output if it
/// exits first.
fn starts(args: &[&str], env: &[(&str, &str)]) -> Result<(), String> {
    let (mut cmd, _dir) = serve_command(args, env);
    let mut child = cmd.spawn().expect("spawn mtgp serve");
    let stdout = child.stdout.take().expect("stdout");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if line.contains("listening") {
                let _ = tx.send(());
                return;
            }
        }
    });
    // A generous bound so a broken start fails the test instead of hanging it.
    let listening = rx.recv_timeout(Duration::from_secs(60)).is_ok();
    let _ = child.kill();
    let out = child.wait_with_output().expect("wait");
    if listening {
        Ok(())
    } else {
        Err(format!(
            "{}: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        ))
    }
}

#[test]
fn serve_refuses_a_non_loopback_address_without_auth() {
    let (mut cmd, _dir) = serve_command(&["--addr", "0.0.0.0:0"], &[]);
    let out = cmd.output().expect("run mtgp serve");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("refusing to serve on 0.0.0.0"), "{stderr}");
    assert!(stderr.contains("--insecure-no-auth"), "{stderr}");

    starts(&["--addr", "0.0.0.0:0", "--insecure-no-auth"], &[]).expect("insecure flag");
    starts(&["--addr", "0.0.0.0:0"], &[("MTGP_INSECURE_NO_AUTH", "1")])
        .expect("MTGP_INSECURE_NO_AUTH=1");
    let (mut cmd, _dir) =
        serve_command(&["--addr", "0.0.0.0:0"], &[("MTGP_INSECURE_NO_AUTH", "0")]);
    let out = cmd.output().expect("run mtgp serve");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("refusing to serve on 0.0.0.0"), "{stderr}");
    starts(&["--addr", "0.0.0.0:0"], &[("MTGP_AUTH", "writes")]).expect("MTGP_AUTH=writes");
    starts(&["--addr", "127.0.0.1:0"], &[]).expect("loopback without auth");
}

/// `mtgp token <args> --database-url <url>`: success, stdout, stderr.
fn token_cli(url: &str, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(binary())
        .env_clear()
        .arg("token")
        .args(args)
        .args(["--database-url", url])
        .output()
        .expect("run mtgp token");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_token_command_creates_lists_and_revokes() {
    let (dir, url) = temp_db();
    let (ok, write, err) = token_cli(&url, &["create", "--scope", "write", "--name", "ci"]);
    assert!(ok, "{err}");
    let write = write.trim().to_owned();
    assert!(mtgp_core::tokens::well_formed(&write), "{write}");
    let (ok, read, err) = token_cli(&url, &["create", "--scope", "read"]);
    assert!(ok, "{err}");
    let read = read.trim().to_owned();
    assert_ne!(read, write);
    let (ok, _, err) = token_cli(&url, &["create", "--scope", "read", "--name", "ci"]);
    assert!(!ok && err.contains("already exists"), "{err}");

    let (ok, listed, _) = token_cli(&url, &["list"]);
    assert!(ok);
    let lines: Vec<&str> = listed.lines().collect();
    assert_eq!(lines.len(), 3, "{listed}");
    assert!(
        lines[0].starts_with("ID") && lines[0].contains("REVOKED"),
        "{listed}"
    );
    assert!(
        lines[1].contains(" ci ") && lines[1].contains(" write "),
        "{listed}"
    );
    assert!(lines[2].contains(" read "), "{listed}");
    assert!(!listed.contains(&write[5..]) && !listed.contains(&read[5..]));
    // The database holds the hash, never the token.
    let store = open_store(&url).await;
    let mut hashes = store.token_hashes().await.expect("hashes");
    hashes.sort();
    let mut expected = vec![
        mtgp_core::tokens::hash(&write),
        mtgp_core::tokens::hash(&read),
    ];
    expected.sort();
    assert_eq!(hashes, expected);
    store.close().await;

    let mut config = test_config(&url, 0);
    config.http.auth = AuthSettings {
        mode: AuthMode::Writes,
        cache_ttl: Duration::ZERO,
        ..AuthSettings::default()
    };
    let app = spawn_with(config).await;
    let made = call(
        &app,
        Method::POST,
        "/v1/datasets",
        Some(&write),
        new_dataset("a"),
    )
    .await;
    assert_eq!(made.0, 201, "{}", made.3);
    let weak = call(
        &app,
        Method::POST,
        "/v1/datasets",
        Some(&read),
        new_dataset("b"),
    )
    .await;
    assert_eq!(weak.0, 403);

    let (ok, _, err) = token_cli(&url, &["revoke", "ci"]);
    assert!(ok, "{err}");
    let refused = call(
        &app,
        Method::POST,
        "/v1/datasets",
        Some(&write),
        new_dataset("c"),
    )
    .await;
    assert_problem(&refused, 401, "invalid_token");
    let (ok, _, err) = token_cli(&url, &["revoke", "ci"]);
    assert!(!ok && err.contains("already revoked"), "{err}");
    let (ok, _, err) = token_cli(&url, &["revoke", "nobody"]);
    assert!(!ok && err.contains("not found"), "{err}");
    let (_, listed, _) = token_cli(&url, &["list"]);
    let ci = listed
        .lines()
        .find(|l| l.contains(" ci "))
        .expect("ci listed");
    assert!(!ci.trim_end().ends_with('-'), "revoked time shown: {ci}");
    app.stop().await;
    drop(dir);
}
