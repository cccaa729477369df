//! The workspace's crates depend on each other only along the arrows `docs/design.md` §3 draws:
//! a crate that took a dependency against them would compile, so this test is what keeps them.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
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

/// The top-level module a source file of a crate belongs to (`None` for the crate root).
fn top_module(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).ok()?;
    let first = rel.components().next()?.as_os_str().to_str()?;
    let name = first.strip_suffix(".rs").unwrap_or(first);
    (!matches!(name, "lib" | "main")).then(|| name.to_owned())
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("a source directory") {
        let path = entry.expect("an entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The arrows between a crate's top-level modules: `crate::b` named in code (not in comments) of a
/// file under module `a`.
fn module_arrows(src: &Path) -> BTreeSet<(String, String)> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: BTreeSet<String> = files.iter().filter_map(|f| top_module(src, f)).collect();
    let mut arrows = BTreeSet::new();
    for file in &files {
        let Some(from) = top_module(src, file) else {
            continue;
        };
        let text = std::fs::read_to_string(file).expect("a source file");
        for line in text.lines() {
            let code = line.split("//").next().unwrap_or_default();
            for (at, _) in code.match_indices("crate::") {
                let to: String = code[at + 7..]
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if to != from && modules.contains(&to) {
                    arrows.insert((from.clone(), to));
                }
            }
        }
    }
    arrows
}

#[test]
fn no_crate_has_a_circle_between_its_modules() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for krate in ["gp", "store", "plot", "lab", "core", "http", "."] {
        let src = root.join(krate).join("src");
        let arrows = module_arrows(&src);
        let reaches = |from: &str, to: &str| {
            let mut seen = BTreeSet::new();
            let mut stack = vec![from.to_owned()];
            while let Some(m) = stack.pop() {
                for (a, b) in &arrows {
                    if *a == m && seen.insert(b.clone()) {
                        stack.push(b.clone());
                    }
                }
            }
            seen.contains(to)
        };
        let circles: Vec<&(String, String)> =
            arrows.iter().filter(|(a, b)| reaches(b, a)).collect();
        assert!(
            circles.is_empty(),
            "{krate}: modules in a circle: {circles:?}"
        );
    }
}
