//! A band plot's legend rows.

use plotters::prelude::*;

use super::figure::TrueCurve;
use super::{BandPlot, NEW_TASK_RADIUS, TRAIN_RADIUS, truth_colour};
use crate::legend::{Glyph, LegendEntry, Stroke};

pub(super) fn legend_entries(plot: &BandPlot, truths: &[TrueCurve]) -> Vec<LegendEntry> {
    let mut entries: Vec<LegendEntry> = plot
        .series
        .iter()
        .enumerate()
        .map(|(i, s)| LegendEntry {
            label: if s.new_task {
                format!("{} (new): mean ± 2σ", s.task)
            } else {
                format!("{}: mean ± 2σ", s.task)
            },
            glyph: Glyph::Line {
                colour: s.colour(i),
                width: 2,
                stroke: Stroke::Solid,
                band: true,
            },
        })
        .collect();
    let own_truth = |t: &&TrueCurve| truth_colour(plot, t).1;
    if plot.series.iter().any(|s| s.truth.is_some()) || truths.iter().any(|t| own_truth(&t)) {
        entries.push(LegendEntry {
            label: "true function".to_string(),
            glyph: Glyph::Line {
                colour: BLACK,
                width: 1,
                stroke: Stroke::Dashed,
                band: false,
            },
        });
    }
    for truth in truths.iter().filter(|t| !own_truth(t)) {
        entries.push(LegendEntry {
            label: format!("{}: true function", truth.task),
            glyph: Glyph::Line {
                colour: truth_colour(plot, truth).0,
                width: 1,
                stroke: Stroke::Dotted,
                band: false,
            },
        });
    }
    if plot
        .series
        .iter()
        .any(|s| !s.new_task && !s.train_x.is_empty())
    {
        entries.push(LegendEntry {
            label: "training points".to_string(),
            glyph: Glyph::Marker {
                colour: RGBColor(0x77, 0x77, 0x77),
                radius: TRAIN_RADIUS,
                ring: false,
            },
        });
    }
    if plot
        .series
        .iter()
        .any(|s| s.new_task && !s.train_x.is_empty())
    {
        entries.push(LegendEntry {
            label: "new-task points".to_string(),
            glyph: Glyph::Marker {
                colour: RGBColor(0x77, 0x77, 0x77),
                radius: NEW_TASK_RADIUS,
                ring: true,
            },
        });
    }
    if plot.series.iter().any(|s| !s.suggested_x.is_empty()) {
        entries.push(LegendEntry {
            label: "suggested next, in order".to_string(),
            glyph: Glyph::Marker {
                colour: WHITE,
                radius: NEW_TASK_RADIUS + 1,
                ring: true,
            },
        });
    }
    entries
}
