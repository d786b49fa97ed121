//! Reading a table for plotting, through the one CSV reading layer.

use std::io::{BufRead, BufReader, Read};

use crate::error::{InputError, PlotError};
use crate::input::{CsvInput, Header, MAX_LINE_BYTES, Source, parse_finite};
use crate::rig::Rig;

use super::{Angle, CountLog, Length, PlotTable, TableData, Trajectory, Trouble};

/// Of the rig's delimiter, a comma and a tab, the one found most often in a header line
/// (the rig's on a tie, then the comma).
fn sniff(head: &[u8], rig: u8) -> u8 {
    let mut best = (0, rig);
    for d in [rig, b',', b'\t'] {
        let n = head.iter().filter(|&&b| b == d).count();
        if n > best.0 {
            best = (n, d);
        }
    }
    best.1
}

/// The informational flag every row has without an encoder: not trouble.
const INFORMATIONAL: &str = "theta6_assumed";

/// Reads a table for plotting. A header holding the rig's receiver columns (`wrist1`…,
/// `tool1`…) makes it a count log; one holding trajectory columns a trajectory table.
/// The delimiter is the one of the rig's, a comma (as `run` writes CSV) and a tab
/// (`--format tsv`) that splits the header into the most fields.
pub fn read_table(source: &Source, rig: &Rig) -> Result<PlotTable, PlotError> {
    let name = match source {
        Source::Stdin => "stdin".to_string(),
        Source::File(p) => p
            .file_name()
            .map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned()),
    };
    let io_err = |e| InputError::Io {
        file: source.name(),
        source: e,
    };
    // The header line is read ahead to choose the delimiter, then read again as CSV.
    let mut r = BufReader::with_capacity(1 << 16, source.open()?);
    let mut head = Vec::new();
    loop {
        let n = (&mut r)
            .take(MAX_LINE_BYTES)
            .read_until(b'\n', &mut head)
            .map_err(io_err)?;
        if n == 0 || head.iter().any(|b| !b.is_ascii_whitespace()) {
            break;
        }
    }
    let delimiter = sniff(&head, rig.log.delimiter);
    let csv = CsvInput::new(std::io::Cursor::new(head).chain(r), source.name(), delimiter);
    let data = read_any(csv, rig)?;
    let rows = match &data {
        TableData::Trajectory(t) => t.time_s.len(),
        TableData::Counts(c) => c.time_s.len(),
    };
    if rows == 0 {
        return Err(PlotError::NoRows { file: source.name() });
    }
    Ok(PlotTable {
        name,
        source: source.name(),
        data,
    })
}

/// The trajectory columns, without their unit suffix.
const LENGTH_COLUMNS: [&str; 6] = ["wrist_x", "wrist_y", "wrist_z", "tool_x", "tool_y", "tool_z"];

pub(super) fn read_any<R: std::io::Read>(mut csv: CsvInput<R>, rig: &Rig) -> Result<TableData, PlotError> {
    let receivers: Vec<&str> = rig.log.wrist.iter().chain(&rig.log.tool).map(String::as_str).collect();
    let header = csv.header(|| {
        format!(
            "of a trajectory table (time_s, wrist_x_m … theta6_deg) or of a count log ({} … {})",
            receivers[0], receivers[15]
        )
    })?;
    let file = csv.file().to_string();
    let mut receiver_cols = [None; 16];
    for (k, name) in receivers.iter().enumerate() {
        receiver_cols[k] = header.find(&file, name)?;
    }
    if receiver_cols.iter().any(Option::is_some) {
        return read_counts(csv, &header, rig, receiver_cols).map(TableData::Counts);
    }
    let mut length_cols = [None; 6];
    let mut length = None;
    for (k, base) in LENGTH_COLUMNS.iter().enumerate() {
        if let Some((col, unit)) = find_unit(&header, &file, base, &[("m", Length::M), ("mm", Length::Mm)])? {
            length_cols[k] = Some((col, if unit == Length::Mm { 1e-3 } else { 1.0 }));
            length.get_or_insert(unit);
        }
    }
    let mut angle_cols = [None; 6];
    let mut angle = None;
    for (k, col) in angle_cols.iter_mut().enumerate() {
        let base = format!("theta{}", k + 1);
        if let Some((c, unit)) = find_unit(&header, &file, &base, &[("deg", Angle::Deg), ("rad", Angle::Rad)])? {
            *col = Some((
                c,
                if unit == Angle::Rad {
                    180.0 / std::f64::consts::PI
                } else {
                    1.0
                },
            ));
            angle.get_or_insert(unit);
        }
    }
    if length_cols.iter().chain(&angle_cols).all(Option::is_none) {
        return Err(PlotError::NothingToPlot {
            file,
            line: header.line,
            expected: receivers[..2].join(", ") + " …",
        });
    }
    read_trajectory(csv, &header, length_cols, angle_cols, length, angle).map(TableData::Trajectory)
}

/// The column `base_UNIT` for the first unit the header has; an error when two units of
/// one quantity are both there (which one to plot would be a guess).
fn find_unit<U: Copy>(
    header: &Header,
    file: &str,
    base: &str,
    units: &[(&str, U)],
) -> Result<Option<(usize, U)>, InputError> {
    let mut found: Option<(usize, U, String)> = None;
    for (suffix, unit) in units {
        let name = format!("{base}_{suffix}");
        if let Some(col) = header.find(file, &name)? {
            if let Some((first, _, first_name)) = &found {
                return Err(InputError::DuplicateColumn {
                    file: file.to_string(),
                    line: header.line,
                    name: format!("{first_name} or {name}"),
                    first: first + 1,
                    second: col + 1,
                });
            }
            found = Some((col, *unit, name));
        }
    }
    Ok(found.map(|(c, u, _)| (c, u)))
}

/// Checks a record's width against the header's, naming line and column.
fn check_width<R: std::io::Read>(csv: &CsvInput<R>, header: &Header) -> Result<(), InputError> {
    let width = header.names.len();
    csv.check_width(&header.names, width, width)
}

/// The largest number a table may hold: far beyond any rig, and small enough that the
/// spans of axes (and their conversion to millimetres) stay finite.
const MAX_MAGNITUDE: f64 = 1e12;

/// A numeric field: empty is `None`; anything but a finite number within
/// ±[`MAX_MAGNITUDE`] is an error.
fn number<R: std::io::Read>(
    csv: &CsvInput<R>,
    header: &Header,
    col: usize,
    expected: &'static str,
) -> Result<Option<f64>, InputError> {
    let field = csv.field(col);
    if field.is_empty() {
        return Ok(None);
    }
    parse_finite(field)
        .filter(|v| v.abs() <= MAX_MAGNITUDE)
        .map(Some)
        .ok_or_else(|| InputError::Field {
            file: csv.file().to_string(),
            line: csv.line(),
            column: col + 1,
            name: header.names[col].clone(),
            expected,
            found: csv.field_text(col),
        })
}

fn read_trajectory<R: std::io::Read>(
    mut csv: CsvInput<R>,
    header: &Header,
    length_cols: [Option<(usize, f64)>; 6],
    angle_cols: [Option<(usize, f64)>; 6],
    length: Option<Length>,
    angle: Option<Angle>,
) -> Result<Trajectory, PlotError> {
    let file = csv.file().to_string();
    let time_col = header.find(&file, "time_s")?;
    let status_col = header.find(&file, "status")?;
    let flags_col = header.find(&file, "flags")?;
    let label_cols = [
        header.find(&file, "shoulder")?,
        header.find(&file, "elbow")?,
        header.find(&file, "wrist")?,
    ];
    let mut t = Trajectory {
        has_time: time_col.is_some(),
        length,
        angle,
        ..Trajectory::default()
    };
    for (k, c) in length_cols.iter().chain(&angle_cols).enumerate() {
        t.present[k] = c.is_some();
    }
    while csv.next_record()? {
        check_width(&csv, header)?;
        t.time_s.push(match time_col {
            Some(c) => number(&csv, header, c, "a time in seconds within ±1e12")?,
            None => None,
        });
        for (k, c) in length_cols.iter().enumerate() {
            let v = match c {
                Some((col, scale)) => number(&csv, header, *col, "a length within ±1e12")?.map(|v| v * scale),
                None => None,
            };
            if k < 3 {
                t.wrist_m[k].push(v);
            } else {
                t.tool_m[k - 3].push(v);
            }
        }
        for (k, c) in angle_cols.iter().enumerate() {
            t.theta_deg[k].push(match c {
                Some((col, scale)) => number(&csv, header, *col, "an angle within ±1e12")?.map(|v| v * scale),
                None => None,
            });
        }
        let labels = label_cols.map(|c| c.map(|c| csv.field_text(c)));
        t.config.push(match labels {
            [Some(s), Some(e), Some(w)] if !s.is_empty() && !e.is_empty() && !w.is_empty() => Some([s, e, w]),
            _ => None,
        });
        let flags: Vec<String> = flags_col.map_or_else(Vec::new, |c| {
            csv.field_text(c)
                .split(';')
                .map(str::trim)
                .filter(|f| !f.is_empty() && *f != INFORMATIONAL)
                .map(String::from)
                .collect()
        });
        let trouble = match status_col.map(|c| csv.field_text(c)) {
            Some(s) if s == "ok" || s.is_empty() => None,
            Some(s) => Some(Trouble { status: s, flags }),
            None if !flags.is_empty() => Some(Trouble {
                status: "flags".to_string(),
                flags,
            }),
            None => None,
        };
        t.trouble.push(trouble);
    }
    Ok(t)
}

fn read_counts<R: std::io::Read>(
    mut csv: CsvInput<R>,
    header: &Header,
    rig: &Rig,
    cols: [Option<usize>; 16],
) -> Result<CountLog, PlotError> {
    let file = csv.file().to_string();
    let time_col = header.find(&file, &rig.log.time_s)?;
    let mut log = CountLog {
        has_time: time_col.is_some(),
        ..CountLog::default()
    };
    let sensor = &rig.sensor;
    while csv.next_record()? {
        check_width(&csv, header)?;
        log.time_s.push(match time_col {
            Some(c) => number(&csv, header, c, "a time in seconds within ±1e12")?,
            None => None,
        });
        for (k, col) in cols.iter().enumerate() {
            let Some(col) = *col else { continue };
            let count = crate::log::parse_count(csv.field(col)).ok_or_else(|| InputError::Field {
                file: file.clone(),
                line: csv.line(),
                column: col + 1,
                name: header.names[col].clone(),
                expected: "a non-negative integer count (empty or 0 for no echo)",
                found: csv.field_text(col),
            })?;
            // The pipeline's own test of an echo (sensor.rs): 0, at or above max_count,
            // or within the latency is no echo.
            let echo = count != 0 && count < sensor.max_count && f64::from(count) > sensor.latency_counts;
            let v = echo.then_some(count);
            if k < 8 {
                log.wrist[k].push(v);
            } else {
                log.tool[k - 8].push(v);
            }
        }
    }
    Ok(log)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<TableData, PlotError> {
        read_any(
            CsvInput::new(text.as_bytes(), "t.csv".to_string(), b','),
            &Rig::default(),
        )
    }

    #[test]
    fn columns_are_found_by_name_and_unit_and_empty_fields_are_gaps() {
        let t = read(
            "status,theta1_rad,time_s,wrist_x_mm,flags\nok,0,0,1000,\nno_fix,,0.1, ,unreachable\n ok , 1,0.2,2000 ,theta6_assumed\n",
        );
        let TableData::Trajectory(t) = t.unwrap() else {
            panic!("not a trajectory")
        };
        assert_eq!(t.wrist_m[0], vec![Some(1.0), None, Some(2.0)]);
        assert!((t.theta_deg[0][2].unwrap() - 57.29578).abs() < 1e-4);
        assert_eq!((t.length, t.angle), (Some(Length::Mm), Some(Angle::Rad)));
        assert!(t.present[0] && !t.present[1] && t.present[6]);
        assert_eq!(t.trouble[1].as_ref().unwrap().label(), "no_fix: unreachable");
        assert_eq!(t.trouble[2], None);
        assert!(t.has_time);
    }

    #[test]
    fn a_truth_table_has_no_trouble_and_a_log_counts_blocked_receivers_as_none() {
        let TableData::Trajectory(t) = read("time_s,theta1_deg,reachable\n0,1,false\n").unwrap() else {
            panic!("not a trajectory")
        };
        assert_eq!(t.trouble, vec![None]);
        let TableData::Counts(c) = read("wrist2,tool8\n0,\n65535,7\n12,5\n").unwrap() else {
            panic!("not a log")
        };
        assert!(!c.has_time);
        assert_eq!(c.wrist[1], vec![None, None, Some(12)]);
        assert_eq!(c.tool[7], vec![None, Some(7), Some(5)]);
        assert!(c.wrist[0].is_empty());
    }

    #[test]
    fn the_delimiter_is_the_one_that_splits_the_header() {
        assert_eq!(sniff(b"time_s,wrist_x_m,theta1_deg\n", b','), b',');
        assert_eq!(sniff(b"time_s\twrist_x_m\ttheta1_deg\n", b','), b'\t');
        assert_eq!(sniff(b"t;W1;W2;tool1\n", b';'), b';');
        assert_eq!(sniff(b"time_s,wrist_x_m\n", b';'), b',');
        assert_eq!(sniff(b"theta1_deg\n", b';'), b';');
    }

    #[test]
    fn bad_tables_are_errors_with_their_place() {
        let e = read("time_s,temp_c\n0,20\n").unwrap_err();
        assert!(matches!(e, PlotError::NothingToPlot { line: 1, .. }), "{e}");
        assert!(e.to_string().contains("wrist1"), "{e}");
        let e = read("wrist_x_m,wrist_x_mm\n0,1\n").unwrap_err().to_string();
        assert!(e.contains("wrist_x_m or wrist_x_mm"), "{e}");
        let e = read("time_s,wrist_x_m\n0,1\n1,nan\n").unwrap_err().to_string();
        assert!(e.starts_with("t.csv:3:2: column \"wrist_x_m\""), "{e}");
        let e = read("time_s,wrist_x_m\n0\n").unwrap_err().to_string();
        assert!(e.starts_with("t.csv:2:2: row has 1 fields"), "{e}");
        let e = read("wrist1\n-3\n").unwrap_err().to_string();
        assert!(e.contains("non-negative integer count"), "{e}");
        assert!(matches!(read(""), Err(PlotError::Input(_))));
    }
}
