//! The built binary as a child process (`mtgp serve`, `mtgp worker`), killed when dropped so a
//! failing test leaves nothing running.

use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

use crate::helpers::binary;

/// A running `mtgp` process.
pub struct Proc {
    child: Child,
}

impl Proc {
    /// `mtgp serve` on `127.0.0.1:port` with `workers` threads and extra environment.
    pub fn serve(db_url: &str, port: u16, workers: usize, env: &[(&str, &str)]) -> Self {
        let addr = format!("127.0.0.1:{port}");
        let workers = workers.to_string();
        Self::spawn(
            &[
                "serve",
                "--addr",
                &addr,
                "--database-url",
                db_url,
                "--workers",
                &workers,
            ],
            env,
        )
    }

    /// `mtgp worker` with `workers` threads and extra environment.
    pub fn worker(db_url: &str, workers: usize, env: &[(&str, &str)]) -> Self {
        let workers = workers.to_string();
        Self::spawn(
            &["worker", "--database-url", db_url, "--workers", &workers],
            env,
        )
    }

    fn spawn(args: &[&str], env: &[(&str, &str)]) -> Self {
        let mut command = Command::new(binary());
        command
            .args(args)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        for (k, v) in env {
            command.env(k, v);
        }
        Self {
            child: command.spawn().expect("spawning mtgp"),
        }
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends `signal` (a name `kill -s` knows: TERM, STOP, ...).
    pub fn signal(&self, signal: &str) {
        let status = Command::new("kill")
            .args(["-s", signal, &self.pid().to_string()])
            .status()
            .expect("running kill");
        assert!(status.success(), "kill -s {signal} failed");
    }

    /// SIGKILL, then reap.
    pub fn kill9(&mut self) {
        self.child.kill().expect("SIGKILL");
        self.child.wait().expect("reaping");
    }

    /// Waits for the process to exit by itself.
    pub fn wait(&mut self) -> ExitStatus {
        self.child.wait().expect("waiting")
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A port nothing listens on (yet).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port()
}

/// Waits until `base` answers `/readyz` with 200.
pub async fn wait_up(client: &reqwest::Client, base: &str) {
    for _ in 0..600 {
        if client
            .get(format!("{base}/readyz"))
            .send()
            .await
            .is_ok_and(|r| r.status() == 200)
        {
            return;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("the server at {base} did not come up");
}
