//! The simulator's CSV: header `task,p1,…,p6,c1,…,c6`, one row per measurement, numbers in
//! Rust's shortest round-trip form (so reading gives back the same `f64`s).

use std::io::{Read, Write};

use super::{Row, SimError};

/// The header, exactly.
pub const HEADER: [&str; 13] = [
    "task", "p1", "p2", "p3", "p4", "p5", "p6", "c1", "c2", "c3", "c4", "c5", "c6",
];

/// Writes `rows` with the header.
pub fn write<W: Write>(rows: &[Row], out: W) -> Result<(), SimError> {
    let mut writer = ::csv::Writer::from_writer(out);
    writer.write_record(HEADER)?;
    for row in rows {
        let mut record = Vec::with_capacity(13);
        record.push(row.task.clone());
        record.extend(row.pressures.iter().chain(&row.cables).map(f64::to_string));
        writer.write_record(&record)?;
    }
    writer.flush().map_err(::csv::Error::from)?;
    Ok(())
}

/// Reads a table written by [`write`]; the header must match exactly.
pub fn read<R: Read>(input: R) -> Result<Vec<Row>, SimError> {
    let mut reader = ::csv::Reader::from_reader(input);
    let header = reader.headers()?.clone();
    if header.iter().ne(HEADER) {
        return Err(SimError::BadCsv {
            line: 1,
            message: format!("header must be {}", HEADER.join(",")),
        });
    }
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record?;
        let line = record.position().map_or(0, |p| p.line());
        let mut numbers = [0.0; 12];
        for (k, value) in numbers.iter_mut().enumerate() {
            *value = record[k + 1].parse().map_err(|_| SimError::BadCsv {
                line,
                message: format!("{} is not a number: {:?}", HEADER[k + 1], &record[k + 1]),
            })?;
        }
        let mut pressures = [0.0; 6];
        let mut cables = [0.0; 6];
        pressures.copy_from_slice(&numbers[..6]);
        cables.copy_from_slice(&numbers[6..]);
        rows.push(Row {
            task: record[0].to_string(),
            pressures,
            cables,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::super::{DEFAULT_LOADS, Preset, dataset};
    use super::*;

    fn written(preset: Preset) -> (Vec<Row>, String) {
        let rows = dataset(preset, 11, &DEFAULT_LOADS).unwrap();
        let mut out = Vec::new();
        write(&rows, &mut out).unwrap();
        (rows, String::from_utf8(out).unwrap())
    }

    #[test]
    fn header_row_counts_and_task_names() {
        for (preset, per_task) in [(Preset::Small, 51), (Preset::Big, 216)] {
            let (_, text) = written(preset);
            let mut lines = text.lines();
            assert_eq!(
                lines.next(),
                Some("task,p1,p2,p3,p4,p5,p6,c1,c2,c3,c4,c5,c6")
            );
            let tasks: Vec<&str> = lines.map(|l| l.split(',').next().unwrap()).collect();
            assert_eq!(tasks.len(), 6 * per_task);
            for (k, name) in ["0g", "78g", "200g", "300g", "430g", "600g"]
                .iter()
                .enumerate()
            {
                let block = &tasks[k * per_task..(k + 1) * per_task];
                assert!(block.iter().all(|t| t == name), "{name}");
            }
        }
    }

    #[test]
    fn small_sweep_is_chamber_1_in_steps_of_0_03_with_2_3_at_full_pressure() {
        let (_, text) = written(Preset::Small);
        let first_task: Vec<Vec<f64>> = text
            .lines()
            .skip(1)
            .take(51)
            .map(|l| {
                l.split(',')
                    .skip(1)
                    .take(6)
                    .map(|v| v.parse().unwrap())
                    .collect()
            })
            .collect();
        for (i, p) in first_task.iter().enumerate() {
            assert!((p[0] - 0.03 * i as f64).abs() < 1e-12);
            assert_eq!(&p[1..], &[1.5, 1.5, 0.0, 0.0, 0.0]);
        }
    }

    #[test]
    fn big_sweep_covers_the_grid_of_chambers_1_to_3_once() {
        let rows = dataset(Preset::Big, 0, &[0]).unwrap();
        let mut seen: Vec<[i64; 3]> = rows
            .iter()
            .map(|r| [0, 1, 2].map(|k| (r.pressures[k] / 0.3).round() as i64))
            .collect();
        assert!(rows.iter().all(|r| r.pressures[3..] == [0.0; 3]));
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), 216);
        assert!(seen.iter().flatten().all(|&level| (0..=5).contains(&level)));
    }

    #[test]
    fn parses_back_to_the_same_numbers() {
        for preset in [Preset::Small, Preset::Big] {
            let (rows, text) = written(preset);
            let back = read(text.as_bytes()).unwrap();
            assert_eq!(back, rows);
        }
    }

    #[test]
    fn a_foreign_header_or_a_non_number_is_rejected() {
        assert!(matches!(
            read("task,p1\n0g,1\n".as_bytes()),
            Err(SimError::BadCsv { line: 1, .. })
        ));
        let (_, text) = written(Preset::Small);
        let broken = text.replacen("0g,0,", "0g,zero,", 1);
        assert!(matches!(
            read(broken.as_bytes()),
            Err(SimError::BadCsv { line: 2, .. })
        ));
    }
}
