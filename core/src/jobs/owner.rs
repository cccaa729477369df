//! Who holds a lease, and whether that holder is certainly gone.
//!
//! A lease owner is `host:pid:nonce`: `host` names the machine and its process-id namespace, `pid`
//! the process, `nonce` one start of it. Several processes (`mtgp serve`, `mtgp worker`) may share
//! one database, so a running job can only be taken from its holder when the holder is known to be
//! dead: on this host, with a pid that no longer runs (or that is this very process, started
//! afresh). Anything else — another host, an owner written in another format, a pid that runs —
//! waits for its lease to run out.

use std::path::Path;
use std::sync::OnceLock;

/// A fresh owner id for this process.
pub fn new_owner() -> String {
    format!("{}:{}:{}", this_host(), std::process::id(), nonce())
}

/// Whether the process that wrote `owner` has certainly exited (`me` is this process's owner).
pub fn is_certainly_dead(owner: &str, me: &str) -> bool {
    if owner == me {
        return false;
    }
    let Some((host, pid)) = parse(owner) else {
        return false;
    };
    if host != this_host() {
        return false;
    }
    // Same pid, other nonce: an earlier start of this pid (a container's pid 1 after a restart).
    pid == std::process::id() || !pid_runs(pid)
}

/// `(host, pid)` of a `host:pid:nonce` owner.
fn parse(owner: &str) -> Option<(&str, u32)> {
    let mut parts = owner.rsplitn(3, ':');
    let _nonce = parts.next()?;
    let pid = parts.next()?.parse().ok()?;
    let host = parts.next()?;
    Some((host, pid))
}

/// The host name plus the pid namespace: the same pid means the same process only within one.
fn this_host() -> &'static str {
    static HOST: OnceLock<String> = OnceLock::new();
    HOST.get_or_init(read_host)
}

fn read_host() -> String {
    let name = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().replace(':', "_"))
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".into());
    match std::fs::read_link("/proc/self/ns/pid") {
        // "pid:[4026531836]"
        Ok(ns) => {
            let ns = ns.to_string_lossy();
            let inode: String = ns.chars().filter(char::is_ascii_digit).collect();
            format!("{name}/{inode}")
        }
        Err(_) => name,
    }
}

/// Whether `pid` runs (a zombie, exited but not yet reaped, does not). Where `/proc` is missing
/// nothing can be known, so every pid counts as running and only leases decide.
fn pid_runs(pid: u32) -> bool {
    if !Path::new("/proc/self").exists() {
        return true;
    }
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // "pid (comm) S ...": the state follows the last ')' (comm may contain anything).
        Ok(stat) => !matches!(
            stat.rsplit_once(')')
                .map(|(_, rest)| rest.trim_start().chars().next()),
            Some(Some('Z' | 'X'))
        ),
        Err(_) => false,
    }
}

fn nonce() -> String {
    let id = uuid::Uuid::new_v4().simple().to_string();
    id[..12].to_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn owners_parse_back_to_their_host_and_pid() {
        let me = new_owner();
        assert_eq!(parse(&me), Some((this_host(), std::process::id())));
        assert_eq!(parse("a:b:c:17:n"), Some(("a:b:c", 17)));
        assert_eq!(parse("1234-uuid"), None);
        assert_eq!(parse("host:notapid:n"), None);
    }

    #[cfg(unix)]
    #[test]
    fn only_an_exited_process_on_this_host_is_dead() {
        let me = new_owner();
        let host = this_host();
        assert!(!is_certainly_dead(&me, &me));
        // An earlier start of this very pid.
        let pid = std::process::id();
        assert!(is_certainly_dead(&format!("{host}:{pid}:other"), &me));
        // A child while it runs, then once it has exited (a zombie until reaped: its pid cannot
        // be reused meanwhile, so the answer is certain).
        let mut child = std::process::Command::new("sleep")
            .arg("30")
            .spawn()
            .unwrap();
        let owner = format!("{host}:{}:n", child.id());
        assert!(!is_certainly_dead(&owner, &me));
        child.kill().unwrap();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while !is_certainly_dead(&owner, &me) {
            assert!(
                std::time::Instant::now() < deadline,
                "the killed child still runs"
            );
            std::thread::yield_now();
        }
        child.wait().unwrap();
        // Another host, another format.
        assert!(!is_certainly_dead(&format!("elsewhere:{pid}:n"), &me));
        assert!(!is_certainly_dead("1234-legacy", &me));
    }
}
