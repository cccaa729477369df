//! The workspace's crates depend on each other only along the arrows `docs/design.md` §3 draws:
//! a crate that took a dependency against them would compile, so this test is what keeps them.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

use serde_json::Value;

/// Each workspace crate and the workspace crates it may depend on (not counting dev-dependencies).
const ALLOWED: [(&str, &[&str]); 7] = [
    ("mtgp-gp", &[]),
    ("mtgp-store", &[]),
    ("mtgp-plot", &[]),
    ("mtgp-lab", &["mtgp-gp", "mtgp-plot"]),
    ("mtgp-core", &["mtgp-gp", "mtgp-store", "mtgp-plot"]),
    ("mtgp-http", &["mtgp-core"]),
    ("mtgp", &["mtgp-core", "mtgp-http", "mtgp-lab"]),
];

#[test]
fn every_crate_depends_only_on_the_layers_below_it() {
    let out = Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("running cargo metadata");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let metadata: Value = serde_json::from_slice(&out.stdout).expect("metadata JSON");
    let packages = metadata["packages"].as_array().expect("packages");
    let members: BTreeSet<&str> = packages
        .iter()
        .map(|p| p["name"].as_str().expect("name"))
        .collect();
    let allowed: BTreeMap<&str, &[&str]> = ALLOWED.into_iter().collect();
    assert_eq!(
        members,
        allowed.keys().copied().collect(),
        "the crates of the workspace are the ones listed here"
    );
    for package in packages {
        let name = package["name"].as_str().expect("name");
        let uses: BTreeSet<&str> = package["dependencies"]
            .as_array()
            .expect("dependencies")
            .iter()
            .filter(|d| d["kind"].is_null())
            .map(|d| d["name"].as_str().expect("name"))
            .filter(|d| members.contains(d))
            .collect();
        let wrong: Vec<&&str> = uses.iter().filter(|d| !allowed[name].contains(d)).collect();
        assert!(
            wrong.is_empty(),
            "{name} depends on {wrong:?} against the layers"
        );
    }
}
