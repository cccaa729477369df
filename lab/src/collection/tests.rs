use super::*;

#[test]
fn evenly_spaced_rows_are_distinct_pool_rows_from_the_lowest_input_to_the_highest() {
    let problem = Problem::new(Preset::Small, 0).unwrap();
    let all = evenly_spaced(&problem, 10);
    let input = |i: usize| problem.encode(problem.new_task_row(i), DIRECTION).0[0];
    let (lo, hi) = problem
        .pool
        .iter()
        .map(|&i| input(i))
        .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
    for (k, rows) in (FIRST_ROWS..=10).zip(&all) {
        assert_eq!(rows.len(), k);
        let mut distinct = rows.clone();
        distinct.sort_unstable();
        distinct.dedup();
        assert_eq!(distinct.len(), k);
        assert!(rows.iter().all(|r| problem.pool.contains(r)));
        let xs: Vec<f64> = rows.iter().map(|&i| input(i)).collect();
        assert!(xs.windows(2).all(|w| w[0] <= w[1]));
        assert_eq!((xs[0], xs[k - 1]), (lo, hi));
    }
}

#[test]
fn a_short_study_scores_every_strategy_and_writes_its_files() {
    let out = tempfile::tempdir().unwrap();
    let settings = Settings {
        preset: Preset::Small,
        repeats: 2,
        seed: 3,
        restarts: 1,
        max_iterations: 20,
        max_rows: 4,
        previous: 2,
        out: out.path().to_path_buf(),
    };
    let scores = run(&settings).unwrap();
    // Rows 2..=4: evenly spaced once, random and suggested per draw.
    assert_eq!(scores.len(), 3 + 2 * 3 + 2 * 3);
    assert!(
        scores
            .iter()
            .all(|s| s.rmse.is_finite() && s.nll.is_finite())
    );
    // Random and suggested start from the same two rows.
    for repeat in 0..2 {
        let at = |strategy| {
            scores
                .iter()
                .find(|s| s.strategy == strategy && s.repeat == repeat && s.rows == 2)
                .unwrap()
                .rmse
        };
        assert_eq!(at(Strategy::Random), at(Strategy::Suggest));
    }
    for file in ["results.csv", "results.md", "collection.svg"] {
        assert!(out.path().join(file).exists(), "{file}");
    }
    let csv = std::fs::read_to_string(out.path().join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + scores.len());
}
