//! The run's journal: every fit is appended to `results.csv` as soon as it is scored, so a long
//! run that is stopped loses nothing, and `--resume` carries on from the rows already there.
//!
//! `plan.txt` beside it records what the rows depend on (preset, direction, seed, restarts,
//! iterations); resuming under a different setting is refused, while adding repeats, methods,
//! amounts or numbers of previously seen tasks reuses every fit already made.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, bail};

use super::protocol::{Direction, Method};
use super::runner::{Cell, Outcome, Plan};

/// The columns of `results.csv`.
pub const COLUMNS: [&str; 8] = [
    "direction",
    "method",
    "amount_pct",
    "prev_tasks",
    "repeat",
    "nll",
    "rmse",
    "fit_seconds",
];

/// An open journal, appended to from the fitting threads.
pub struct Journal {
    path: PathBuf,
    writer: Mutex<BufWriter<File>>,
}

impl Journal {
    /// Opens the journal in `dir`: with `resume`, reads the fits already recorded (refusing a
    /// different setting); otherwise starts it afresh.
    pub fn open(dir: &Path, plan: &Plan, resume: bool) -> anyhow::Result<(Self, Vec<Outcome>)> {
        let path = dir.join("results.csv");
        let plan_path = dir.join("plan.txt");
        let setting = setting(plan);
        let earlier = if resume && path.exists() {
            let recorded = std::fs::read_to_string(&plan_path)
                .with_context(|| format!("reading {} to resume", plan_path.display()))?;
            if recorded.trim() != setting.trim() {
                bail!(
                    "cannot resume in {}: it was run with\n{}\nbut this run asks for\n{}",
                    dir.display(),
                    recorded.trim(),
                    setting.trim()
                );
            }
            read(&path, plan.direction)?
        } else {
            Vec::new()
        };
        std::fs::write(&plan_path, &setting)
            .with_context(|| format!("writing {}", plan_path.display()))?;
        // Resuming appends (a re-run cell's newer row wins on reading), so no recorded fit is
        // ever rewritten.
        let appending = resume && path.exists();
        let file = OpenOptions::new()
            .create(true)
            .append(appending)
            .write(true)
            .truncate(!appending)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        let journal = Self {
            path,
            writer: Mutex::new(BufWriter::new(file)),
        };
        if !appending {
            journal.write_line(&COLUMNS.map(str::to_owned))?;
        }
        Ok((journal, earlier))
    }

    /// Appends one fit and flushes it to disk.
    pub fn append(&self, direction: Direction, outcome: &Outcome) -> anyhow::Result<()> {
        self.write_line(&record(direction, outcome))
    }

    /// Rewrites the journal with one row per cell (the newest), in a stable order: methods as
    /// listed for the direction, then amount, previously seen tasks and repeat.
    pub fn finish(self, direction: Direction) -> anyhow::Result<()> {
        drop(self.writer);
        let mut outcomes = read(&self.path, direction)?;
        let methods = Method::all(direction);
        let rank = |m: Method| methods.iter().position(|&x| x == m).unwrap_or(usize::MAX);
        outcomes.sort_by_key(|o| {
            (
                rank(o.cell.method),
                o.cell.amount_pct,
                o.cell.previous,
                o.cell.repeat,
            )
        });
        let mut text = COLUMNS.join(",");
        text.push('\n');
        for o in &outcomes {
            text.push_str(&record(direction, o).join(","));
            text.push('\n');
        }
        let tmp = self.path.with_extension("csv.tmp");
        std::fs::write(&tmp, text)
            .and_then(|()| std::fs::rename(&tmp, &self.path))
            .with_context(|| format!("writing {}", self.path.display()))
    }

    fn write_line(&self, fields: &[String]) -> anyhow::Result<()> {
        let mut writer = self.writer.lock().unwrap_or_else(|e| e.into_inner());
        writeln!(writer, "{}", fields.join(","))
            .and_then(|()| writer.flush())
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

/// What the recorded numbers depend on besides the cell.
fn setting(plan: &Plan) -> String {
    format!(
        "preset={}\ndirection={}\nseed={}\nrestarts={}\nmax_iterations={}\n",
        plan.preset.name(),
        plan.direction.name(),
        plan.seed,
        plan.restarts,
        plan.max_iterations
    )
}

/// One row of `results.csv`.
pub fn record(direction: Direction, o: &Outcome) -> [String; 8] {
    [
        direction.name().to_string(),
        o.cell.method.name().to_string(),
        o.cell.amount_pct.to_string(),
        o.cell.previous.to_string(),
        o.cell.repeat.to_string(),
        o.nll.to_string(),
        o.rmse.to_string(),
        format!("{:.4}", o.fit_seconds),
    ]
}

/// The fits recorded in a `results.csv` of `direction` (the last row of a cell wins). A failed
/// fit was recorded with NaN scores; its error text is in that run's `results.md`.
pub fn read(path: &Path, direction: Direction) -> anyhow::Result<Vec<Outcome>> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let mut outcomes: Vec<Outcome> = Vec::new();
    for (line, record) in reader.records().enumerate() {
        let record = record.with_context(|| format!("{}: line {}", path.display(), line + 2))?;
        let field = |k: usize| record.get(k).unwrap_or_default();
        let bad = |what: &str| anyhow::anyhow!("{}: line {}: {what}", path.display(), line + 2);
        if field(0) != direction.name() {
            return Err(bad("direction differs from this run's"));
        }
        let method = Method::from_name(direction, field(1)).ok_or_else(|| bad("unknown method"))?;
        let number = |k: usize| field(k).parse::<f64>().map_err(|_| bad(COLUMNS[k]));
        let count = |k: usize| field(k).parse::<usize>().map_err(|_| bad(COLUMNS[k]));
        let cell = Cell {
            method,
            amount_pct: u32::try_from(count(2)?).map_err(|_| bad("amount_pct"))?,
            previous: count(3)?,
            repeat: count(4)?,
        };
        let nll = number(5)?;
        let outcome = Outcome {
            cell,
            nll,
            rmse: number(6)?,
            fit_seconds: number(7)?,
            error: nll
                .is_nan()
                .then(|| "failed in an earlier run (see its results.md)".to_owned()),
            model: None,
        };
        outcomes.retain(|o| o.cell != cell);
        outcomes.push(outcome);
    }
    Ok(outcomes)
}
