//! The protocol's bookkeeping, the output files, and the thesis's central finding on the simulator.

use indicatif::ProgressBar;

use super::protocol::{AMOUNTS_PCT, NEW_TASK_G};
use super::report::{nll_of, rmse_of};
use super::*;
use crate::sim::Preset;

#[test]
fn split_sizes_are_the_thesis_counts() {
    // Thesis §3: small has 51 rows per task, 13 for validation, and 2, 4, 8, 27, 34 training rows
    // for 5, 10, 20, 70, 90 %; big has 216 rows and 8 training rows at 5 %.
    let small = Problem::new(Preset::Small, 0).unwrap();
    assert_eq!((small.validation.len(), small.pool.len()), (13, 38));
    let counts: Vec<usize> = AMOUNTS_PCT
        .iter()
        .map(|&a| small.training_rows(a, 0).len())
        .collect();
    assert_eq!(counts, [2, 4, 8, 27, 34]);
    let big = Problem::new(Preset::Big, 0).unwrap();
    assert_eq!((big.validation.len(), big.pool.len()), (54, 162));
    assert_eq!(big.training_rows(5, 0).len(), 8);
}

#[test]
fn training_rows_avoid_the_validation_rows_and_are_nested_across_amounts() {
    let problem = Problem::new(Preset::Small, 3).unwrap();
    for repeat in 0..4 {
        let mut previous: Vec<usize> = Vec::new();
        for &amount in &AMOUNTS_PCT {
            let rows = problem.training_rows(amount, repeat);
            assert!(rows.iter().all(|r| !problem.validation.contains(r)));
            assert!(previous.iter().all(|r| rows.contains(r)));
            previous = rows;
        }
    }
    // Different repeats draw different subsets.
    assert_ne!(problem.training_rows(10, 0), problem.training_rows(10, 1));
}

#[test]
fn training_data_holds_the_previous_tasks_whole_and_the_new_task_last() {
    let problem = Problem::new(Preset::Small, 0).unwrap();
    let rows = problem.training_rows(10, 0);
    let data = problem.training_data(Direction::Forward, 3, &rows).unwrap();
    assert_eq!(data.task_names(), ["0g", "600g", "78g", "430g"]);
    assert_eq!(data.rows_per_task(), [51, 51, 51, rows.len()]);
    // Forward small: input p1, output c4; inverse: swapped.
    let sim = crate::sim::dataset(Preset::Small, 0, &[NEW_TASK_G]).unwrap();
    let row = &sim[rows[0]];
    let last = data.len() - rows.len();
    assert_eq!(data.input(last), [row.pressures[0]]);
    assert_eq!(data.outputs()[last], row.cables[3]);
    let inverse = problem.training_data(Direction::Inverse, 3, &rows).unwrap();
    assert_eq!(inverse.input(last), [row.cables[3]]);
    assert_eq!(inverse.outputs()[last], row.pressures[0]);
    let big = Problem::new(Preset::Big, 0).unwrap();
    assert_eq!(big.dim(Direction::Forward), 3);
    // trajectory has big's inputs, rows and split.
    let trajectory = Problem::new(Preset::Trajectory, 0).unwrap();
    for direction in Direction::ALL {
        assert_eq!(trajectory.dim(direction), 3);
    }
    assert_eq!(
        (trajectory.validation.len(), trajectory.pool.len()),
        (54, 162)
    );
    let data = trajectory
        .training_data(Direction::Inverse, 2, &trajectory.training_rows(5, 0))
        .unwrap();
    assert_eq!(data.rows_per_task(), [216, 216, 8]);
}

#[test]
fn independent_is_fitted_once_per_amount_under_zero_previous_tasks() {
    let plan = Plan::full(Preset::Small, Direction::Forward, 2, 0);
    let cells = plan.cells();
    let independent: Vec<&Cell> = cells
        .iter()
        .filter(|c| c.method == Method::Independent)
        .collect();
    assert_eq!(independent.len(), 5 * 2);
    assert!(independent.iter().all(|c| c.previous == 0));
    let features = cells
        .iter()
        .filter(|c| c.method == Method::FeaturesCv)
        .count();
    assert_eq!(features, 5 * 6 * 2);
}

#[test]
fn a_small_run_writes_the_csv_the_tables_and_the_figures() {
    let plan = Plan {
        methods: vec![Method::FeaturesCv, Method::Independent],
        amounts_pct: vec![5, 20],
        previous: vec![0, 2],
        repeats: 2,
        restarts: 1,
        max_iterations: 30,
        ..Plan::full(Preset::Small, Direction::Forward, 2, 1)
    };
    let problem = Problem::new(plan.preset, plan.seed).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (journal, earlier) = journal::Journal::open(dir.path(), &plan, false).unwrap();
    assert!(earlier.is_empty());
    let results = runner::run(
        &plan,
        &problem,
        &ProgressBar::hidden(),
        &figures::keep_for(&plan),
        earlier,
        &|o| journal.append(plan.direction, o).unwrap(),
    );
    journal.finish(plan.direction).unwrap();
    assert_eq!(results.outcomes.len(), plan.cells().len());
    assert!(results.outcomes.iter().all(|o| o.error.is_none()));
    report::write_all(&results, &problem, dir.path()).unwrap();
    let written = figures::write_all(&results, &problem, dir.path()).unwrap();
    assert_eq!(
        written,
        [
            "fig-3.8-mtgp-features-cv.svg",
            "fig-3.1-data-forward.svg",
            "fig-3.9-mtgp-features-cv.svg",
            "fig-3.4-mtgp-features-cv.svg"
        ]
    );
    for name in &written {
        let svg = std::fs::read_to_string(dir.path().join(name)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{name}");
    }
    let csv = std::fs::read_to_string(dir.path().join("results.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("direction,method,amount_pct,prev_tasks,repeat,nll,rmse,fit_seconds")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 2 amounts × 2 previous × 2 repeats of features, 2 amounts × 2 repeats of independent.
    assert_eq!(rows.len(), 8 + 4);
    // The CSV's numbers are the outcomes' numbers, and the table's means are their means.
    let nll_5_2: Vec<f64> = rows
        .iter()
        .filter(|r| r[1] == "mtgp-features-cv" && r[2] == "5" && r[3] == "2")
        .map(|r| r[5].parse().unwrap())
        .collect();
    assert_eq!(nll_5_2.len(), 2);
    let mean = (nll_5_2[0] + nll_5_2[1]) / 2.0;
    assert!((nll_of(&results, Method::FeaturesCv, 5, 2).mean - mean).abs() < 1e-12);
    let md = std::fs::read_to_string(dir.path().join("results.md")).unwrap();
    assert!(md.contains("## mtgp-features-cv — validation nLL"));
    assert!(md.contains("## independent — validation RMSE"));
    assert!(md.contains(&format!("{mean:.3} ±")));
}

fn csv_rows(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("results.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(str::to_owned)
        .collect()
}

#[test]
fn resuming_keeps_every_recorded_fit_and_adds_only_the_missing_ones() {
    let dir = tempfile::tempdir().unwrap();
    let settings = |repeats: usize| Settings {
        methods: Some(vec!["independent".into(), "mtgp-features-cv".into()]),
        amounts: Some(vec![20]),
        previous: Some(vec![0, 1]),
        restarts: 1,
        max_iterations: 20,
        quiet: true,
        threads: Some(1),
        repeats,
        out: dir.path().to_owned(),
        ..Settings::new(Preset::Small)
    };
    run(&settings(1)).unwrap();
    let first = csv_rows(dir.path());
    // independent once, features under 0 and 1 previously seen tasks.
    assert_eq!(first.len(), 3);
    let more = Settings {
        resume: true,
        ..settings(2)
    };
    run(&more).unwrap();
    let second = csv_rows(dir.path());
    assert_eq!(second.len(), 6);
    // The independent fit of repeat 0 is not one a figure needs, so it is reused as recorded,
    // fit seconds and all (a refit could not reproduce the wall time).
    let independent_0 = |rows: &[String]| {
        rows.iter()
            .find(|r| r.starts_with("forward,independent,20,0,0,"))
            .cloned()
            .unwrap()
    };
    assert_eq!(independent_0(&first), independent_0(&second));
    assert!(
        second
            .iter()
            .any(|r| r.starts_with("forward,independent,20,0,1,"))
    );
    // Another setting cannot be resumed into the same directory.
    let other = Settings {
        resume: true,
        seed: 5,
        ..settings(2)
    };
    let refused = run(&other).unwrap_err().to_string();
    assert!(refused.contains("seed=5"), "{refused}");
    assert_eq!(csv_rows(dir.path()), second);
}

#[test]
fn big_runs_draw_the_posterior_along_a_slice_in_both_directions() {
    for direction in Direction::ALL {
        let dir = tempfile::tempdir().unwrap();
        let featured = figures::featured(direction).name();
        run(&Settings {
            direction,
            methods: Some(vec![featured.to_owned()]),
            amounts: Some(vec![5]),
            previous: Some(vec![1]),
            repeats: 1,
            restarts: 1,
            max_iterations: 15,
            quiet: true,
            out: dir.path().to_owned(),
            ..Settings::new(Preset::Big)
        })
        .unwrap();
        let rows = csv_rows(dir.path());
        assert_eq!(rows.len(), 1, "{rows:?}");
        let nll: f64 = rows[0].split(',').nth(5).unwrap().parse().unwrap();
        assert!(nll.is_finite(), "{direction}: {rows:?}");
        let svg =
            std::fs::read_to_string(dir.path().join(format!("fig-3.9-{featured}.svg"))).unwrap();
        // The title names the slice, and the band is drawn.
        assert!(
            svg.contains("p2 = ") && svg.contains("<polygon"),
            "{direction}"
        );
    }
}

/// The thesis's central result (§3.1, Fig. 3.8), on the simulator: with 5 % and 10 % of the new
/// task's rows and at least two previously seen tasks, the MTGP (features, CV) has a lower mean
/// validation RMSE and nLL than a GP on the new task alone; with 90 % it is within 10 % of it.
///
/// "Within 10 %": RMSE at most 1.1 × independent's; nLL at most independent's + ln 1.1 nats, i.e.
/// the geometric-mean predictive density of the validation rows at least 1/1.1 of independent's.
/// (nLL is a log density, so a ratio of nLLs has no meaning; a difference of logs does.)
///
/// Reduced run: R = 2 draws, 2 restarts × at most 100 iterations per fit (fewer than the
/// experiment's defaults, which can only make the MTGP's optimum worse, not better).
#[test]
fn mtgp_beats_independent_with_little_new_data_and_matches_it_with_much() {
    let plan = Plan {
        methods: vec![Method::FeaturesCv, Method::Independent],
        amounts_pct: vec![5, 10, 90],
        previous: vec![2, 3, 4, 5],
        repeats: 2,
        restarts: 2,
        max_iterations: 100,
        ..Plan::full(Preset::Small, Direction::Forward, 2, 0)
    };
    let problem = Problem::new(plan.preset, plan.seed).unwrap();
    let results = runner::run(
        &plan,
        &problem,
        &ProgressBar::hidden(),
        &|_| false,
        Vec::new(),
        &|_| {},
    );
    let failed: Vec<_> = results
        .outcomes
        .iter()
        .filter(|o| o.error.is_some())
        .collect();
    assert!(failed.is_empty(), "failed fits: {failed:?}");
    let mut table = String::new();
    for &amount in &plan.amounts_pct {
        let independent = (
            rmse_of(&results, Method::Independent, amount, 0).mean,
            nll_of(&results, Method::Independent, amount, 0).mean,
        );
        for &previous in &plan.previous {
            let mtgp = (
                rmse_of(&results, Method::FeaturesCv, amount, previous).mean,
                nll_of(&results, Method::FeaturesCv, amount, previous).mean,
            );
            table += &format!(
                "{amount} % prev {previous}: rmse {:.5} vs {:.5}, nll {:.3} vs {:.3}\n",
                mtgp.0, independent.0, mtgp.1, independent.1
            );
            if amount <= 10 {
                assert!(
                    mtgp.0 < independent.0,
                    "RMSE at {amount} %, {previous}:\n{table}"
                );
                assert!(
                    mtgp.1 < independent.1,
                    "nLL at {amount} %, {previous}:\n{table}"
                );
            } else {
                assert!(
                    mtgp.0 <= 1.1 * independent.0,
                    "RMSE at {amount} %:\n{table}"
                );
                assert!(
                    mtgp.1 <= independent.1 + 1.1f64.ln(),
                    "nLL at {amount} %:\n{table}"
                );
            }
        }
    }
    println!("{table}");
}
