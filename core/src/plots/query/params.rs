//! Reading the plot endpoints' query parameters into checked values.

use std::collections::HashSet;

use super::{QueryError, bad};
use mtgp_plot::PlotSize;

/// Grid size when `grid` is not given.
pub const DEFAULT_GRID: usize = 100;
/// Accepted grid sizes.
pub const GRID_RANGE: std::ops::RangeInclusive<usize> = 2..=1000;

/// The parameters every plot takes: `output`, `width`, `height`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlotQuery {
    /// `output`; `None` means the model's first output.
    pub output: Option<String>,
    /// `width` × `height`, defaults 640 × 400.
    pub size: PlotSize,
}

/// Most inputs a band plot marks as the ones to measure next.
pub const MAX_SUGGESTED: usize = 20;

/// The parameters of `band.svg`.
#[derive(Debug, Clone, PartialEq)]
pub struct BandQuery {
    /// `output`, `width`, `height`.
    pub common: PlotQuery,
    /// Every `task` given, in order; empty means all tasks of the model.
    pub tasks: Vec<String>,
    /// `input`; `None` means the model's first input.
    pub input: Option<String>,
    /// `fixed`, as given: `(column, value)` in order.
    pub fixed: Vec<(String, f64)>,
    /// `grid`, within [`GRID_RANGE`].
    pub grid: usize,
    /// `from`; `None` means the training minimum of `input`.
    pub from: Option<f64>,
    /// `to`; `None` means the training maximum of `input`.
    pub to: Option<f64>,
    /// `include_noise`: the band uses the noisy variance instead of the latent one.
    pub include_noise: bool,
    /// `suggest`: how many inputs to mark as the ones to measure next for each drawn task the
    /// model was adapted to (0: none).
    pub suggest: usize,
}

/// The names [`PlotQuery`] reads.
const COMMON: [&str; 3] = ["output", "width", "height"];
/// The names [`BandQuery`] reads beside those.
const BAND: [&str; 8] = [
    "task",
    "input",
    "fixed",
    "grid",
    "from",
    "to",
    "include_noise",
    "suggest",
];

/// A 422 for the first name that is none of `known`'s, as every other endpoint refuses an unknown
/// query parameter (named by itself; an empty name as `query`).
fn only(pairs: &[(String, String)], known: &[&[&str]]) -> Result<(), QueryError> {
    match pairs
        .iter()
        .find(|(k, _)| !known.iter().any(|names| names.contains(&k.as_str())))
    {
        Some((k, _)) if k.is_empty() => Err(bad("query", "a parameter without a name")),
        Some((k, _)) => Err(bad(k, "not a parameter of this plot")),
        None => Ok(()),
    }
}

impl PlotQuery {
    /// Reads `output`, `width` and `height`; any other name is refused.
    pub fn from_pairs(pairs: &[(String, String)]) -> Result<Self, QueryError> {
        only(pairs, &[&COMMON])?;
        Self::read(pairs)
    }

    fn read(pairs: &[(String, String)]) -> Result<Self, QueryError> {
        let defaults = PlotSize::default();
        let width = single(pairs, "width")?
            .map(|v| parse_u32_in(v, "width", PlotSize::WIDTH_RANGE))
            .transpose()?
            .unwrap_or(defaults.width);
        let height = single(pairs, "height")?
            .map(|v| parse_u32_in(v, "height", PlotSize::HEIGHT_RANGE))
            .transpose()?
            .unwrap_or(defaults.height);
        let output = single(pairs, "output")?
            .map(|v| non_empty(v, "output"))
            .transpose()?;
        Ok(PlotQuery {
            output,
            size: PlotSize { width, height },
        })
    }
}

impl BandQuery {
    /// Reads every parameter of `band.svg`; any other name is refused. Each parameter but `task`
    /// may be given at most once.
    pub fn from_pairs(pairs: &[(String, String)]) -> Result<Self, QueryError> {
        only(pairs, &[&COMMON, &BAND])?;
        let common = PlotQuery::read(pairs)?;
        let tasks = pairs
            .iter()
            .filter(|(k, _)| k == "task")
            .map(|(_, v)| non_empty(v, "task"))
            .collect::<Result<Vec<_>, _>>()?;
        let input = single(pairs, "input")?
            .map(|v| non_empty(v, "input"))
            .transpose()?;
        let fixed = single(pairs, "fixed")?
            .map(parse_fixed)
            .transpose()?
            .unwrap_or_default();
        let grid = match single(pairs, "grid")? {
            None => DEFAULT_GRID,
            Some(v) => {
                let n: usize = v
                    .trim()
                    .parse()
                    .map_err(|_| bad("grid", format!("{v:?} is not a whole number")))?;
                if !GRID_RANGE.contains(&n) {
                    return Err(bad("grid", format!("{n} is outside 2..=1000")));
                }
                n
            }
        };
        let from = single(pairs, "from")?
            .map(|v| parse_finite(v, "from"))
            .transpose()?;
        let to = single(pairs, "to")?
            .map(|v| parse_finite(v, "to"))
            .transpose()?;
        if let (Some(a), Some(b)) = (from, to) {
            if a >= b {
                return Err(bad(
                    "from",
                    format!("from ({a}) must be less than to ({b})"),
                ));
            }
        }
        let suggest = match single(pairs, "suggest")? {
            None => 0,
            Some(v) => {
                let n: usize = v
                    .trim()
                    .parse()
                    .map_err(|_| bad("suggest", format!("{v:?} is not a whole number")))?;
                if n > MAX_SUGGESTED {
                    return Err(bad("suggest", format!("{n} is above {MAX_SUGGESTED}")));
                }
                n
            }
        };
        let include_noise = match single(pairs, "include_noise")?.map(str::trim) {
            None | Some("false") | Some("0") => false,
            Some("true") | Some("1") => true,
            Some(other) => {
                return Err(bad(
                    "include_noise",
                    format!("{other:?} is not true or false"),
                ));
            }
        };
        Ok(BandQuery {
            common,
            tasks,
            input,
            fixed,
            grid,
            from,
            to,
            include_noise,
            suggest,
        })
    }
}

/// The value of a parameter that may appear at most once.
fn single<'a>(pairs: &'a [(String, String)], name: &str) -> Result<Option<&'a str>, QueryError> {
    let mut values = pairs
        .iter()
        .filter(|(k, _)| k == name)
        .map(|(_, v)| v.as_str());
    let first = values.next();
    if values.next().is_some() {
        return Err(bad(name, "given more than once"));
    }
    Ok(first)
}

fn non_empty(v: &str, field: &str) -> Result<String, QueryError> {
    let v = v.trim();
    if v.is_empty() {
        return Err(bad(field, "must not be empty"));
    }
    Ok(v.to_string())
}

fn parse_finite(v: &str, field: &str) -> Result<f64, QueryError> {
    match v.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(bad(field, format!("{v:?} is not a finite number"))),
    }
}

fn parse_u32_in(
    v: &str,
    field: &str,
    range: std::ops::RangeInclusive<u32>,
) -> Result<u32, QueryError> {
    let n: u32 = v
        .trim()
        .parse()
        .map_err(|_| bad(field, format!("{v:?} is not a whole number")))?;
    if !range.contains(&n) {
        return Err(bad(
            field,
            format!("{n} is outside {}..={}", range.start(), range.end()),
        ));
    }
    Ok(n)
}

/// `p2:1.5,p3:1.5` → `[("p2", 1.5), ("p3", 1.5)]`; an empty value means none.
fn parse_fixed(v: &str) -> Result<Vec<(String, f64)>, QueryError> {
    let mut seen = HashSet::new();
    v.split(',')
        .map(str::trim)
        .filter(|part| !part.is_empty())
        .map(|part| {
            let (column, value) = part
                .split_once(':')
                .ok_or_else(|| bad("fixed", format!("{part:?} is not column:value")))?;
            let column = non_empty(column, "fixed")?;
            let value = parse_finite(value, "fixed")?;
            if !seen.insert(column.clone()) {
                return Err(bad("fixed", format!("{column} is given more than once")));
            }
            Ok((column, value))
        })
        .collect()
}
