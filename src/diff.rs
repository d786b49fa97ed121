//! Comparing two trajectory tables (`ulmd diff`), row by row in lockstep so memory stays
//! bounded: numbers within a tolerance chosen by the column's unit suffix, angles modulo a
//! turn, labels, statuses and flags exactly (flags as sets).

use std::fmt::Write as _;
use std::io::Read;

use crate::error::InputError;
use crate::input::CsvInput;

/// Why two tables could not be compared (diff(1)'s "trouble", exit 2).
#[derive(Debug, thiserror::Error)]
pub enum DiffError {
    #[error(transparent)]
    Input(#[from] InputError),
    /// A column asked for with `--columns` that a table lacks.
    #[error("{file}:{line}: no column {columns} (asked for with --columns)")]
    MissingRequested { file: String, line: u64, columns: String },
}

/// Tolerances of a comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Lengths, metres (`_m` columns; `_mm` columns get 1000× this in millimetres).
    pub m: f64,
    /// Angles, degrees (`_deg` columns; `_rad` columns get this in radians), modulo 360°.
    pub deg: f64,
    /// Any other number (time, triple counts).
    pub other: f64,
}

/// How a column is compared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// Numbers within the tolerance (in the column's own unit).
    Number(f64),
    /// Angles within the tolerance, modulo `turn`.
    Angle { tol: f64, turn: f64 },
    /// `;`-separated sets, compared as sets.
    Flags,
    /// Exact text (labels, status), or numbers if both parse.
    Exact,
}

/// The comparison a column gets, from its name.
pub fn kind_of(name: &str, tol: &Tolerances) -> Kind {
    if name == "flags" {
        Kind::Flags
    } else if ["shoulder", "elbow", "wrist", "status", "reachable"].contains(&name) {
        Kind::Exact
    } else if name.ends_with("_deg") {
        Kind::Angle {
            tol: tol.deg,
            turn: 360.0,
        }
    } else if name.ends_with("_rad") {
        Kind::Angle {
            tol: tol.deg.to_radians(),
            turn: std::f64::consts::TAU,
        }
    } else if name.ends_with("_mm") {
        Kind::Number(tol.m * 1000.0)
    } else if name.ends_with("_m") {
        Kind::Number(tol.m)
    } else {
        Kind::Number(tol.other)
    }
}

/// How far apart two cells are: `Some(deviation)` for two numbers (0 for equal text),
/// `None` when they cannot agree (number vs empty, different labels).
pub fn deviation(kind: Kind, a: &str, b: &str) -> Option<f64> {
    if a == b {
        return Some(0.0);
    }
    match kind {
        Kind::Flags => {
            let mut fa: Vec<&str> = a.split(';').filter(|s| !s.is_empty()).collect();
            let mut fb: Vec<&str> = b.split(';').filter(|s| !s.is_empty()).collect();
            fa.sort_unstable();
            fb.sort_unstable();
            (fa == fb).then_some(0.0)
        }
        Kind::Exact => match (parse(a), parse(b)) {
            (Some(x), Some(y)) if x == y => Some(0.0),
            _ => None,
        },
        // A deviation that is not a finite number (1.7e308 against −1.7e308) is a
        // difference, never a pass.
        Kind::Number(_) => Some((parse(a)? - parse(b)?).abs()).filter(|d| d.is_finite()),
        Kind::Angle { turn, .. } => {
            let d = (parse(a)? - parse(b)?).rem_euclid(turn);
            Some(d.min(turn - d)).filter(|d| d.is_finite())
        }
    }
}

fn parse(s: &str) -> Option<f64> {
    s.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

fn tolerance(kind: Kind) -> f64 {
    match kind {
        Kind::Number(t) | Kind::Angle { tol: t, .. } => t,
        Kind::Flags | Kind::Exact => 0.0,
    }
}

/// One differing cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellDiff {
    /// The lines (1-based) of the two rows in their files.
    pub line_a: u64,
    pub line_b: u64,
    pub column: String,
    pub a: String,
    pub b: String,
    /// `None` when the two cannot be compared as numbers.
    pub deviation: Option<f64>,
}

/// The outcome of a comparison.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Report {
    pub rows_a: u64,
    pub rows_b: u64,
    pub columns: Vec<String>,
    pub only_in_a: Vec<String>,
    pub only_in_b: Vec<String>,
    /// Rows with at least one difference.
    pub rows_differing: u64,
    /// The first differing cells, at most `show` rows' worth.
    pub first: Vec<CellDiff>,
    /// Per compared column: the largest numeric deviation, its tolerance, and how many
    /// rows differ in it.
    pub per_column: Vec<(String, f64, f64, u64)>,
}

impl Report {
    pub fn agree(&self) -> bool {
        self.rows_a == self.rows_b && self.only_in_a.is_empty() && self.only_in_b.is_empty() && self.rows_differing == 0
    }

    /// The report as text.
    pub fn render(&self, name_a: &str, name_b: &str) -> String {
        let mut s = String::new();
        if self.agree() {
            let _ = writeln!(
                s,
                "agree: {} rows × {} columns within tolerance",
                self.rows_a,
                self.columns.len()
            );
            return s;
        }
        let _ = writeln!(s, "differ: {name_a} and {name_b}");
        if self.rows_a != self.rows_b {
            let _ = writeln!(s, "  rows: {} vs {}", self.rows_a, self.rows_b);
        }
        if !self.only_in_a.is_empty() {
            let _ = writeln!(s, "  columns only in {name_a}: {}", self.only_in_a.join(", "));
        }
        if !self.only_in_b.is_empty() {
            let _ = writeln!(s, "  columns only in {name_b}: {}", self.only_in_b.join(", "));
        }
        if self.rows_differing > 0 {
            let _ = writeln!(
                s,
                "  {} of {} compared rows differ; first differences:",
                self.rows_differing,
                self.rows_a.min(self.rows_b)
            );
            for d in &self.first {
                let dev = d.deviation.map_or(String::new(), |v| format!(" (off by {v:.6})"));
                let at = if d.line_a == d.line_b {
                    format!("line {}", d.line_a)
                } else {
                    format!("lines {} / {}", d.line_a, d.line_b)
                };
                let _ = writeln!(s, "    {at} {}: {:?} vs {:?}{dev}", d.column, d.a, d.b);
            }
            let _ = writeln!(s, "  largest deviation per column (tolerance; rows differing):");
            for (c, dev, tol, n) in &self.per_column {
                if *n > 0 || *dev > 0.0 {
                    let _ = writeln!(s, "    {c}: {dev:.6} ({tol}; {n})");
                }
            }
        }
        s
    }
}

/// The header of a table to compare: names unique.
fn header_of<R: Read>(t: &mut CsvInput<R>) -> Result<Vec<String>, DiffError> {
    let h = t.header(|| "a header line of column names".to_string())?;
    h.unique(t.file())?;
    Ok(h.names)
}

/// Reads the next row; every row must have its header's width.
fn next_row<R: Read>(t: &mut CsvInput<R>, width: usize, header: &[String]) -> Result<bool, DiffError> {
    if !t.next_record()? {
        return Ok(false);
    }
    t.check_width(header, width, width)?;
    Ok(true)
}

/// Compares two CSV tables; `only` restricts the columns (each must be in both).
pub fn compare<RA: Read, RB: Read>(
    mut ta: CsvInput<RA>,
    mut tb: CsvInput<RB>,
    tol: &Tolerances,
    only: Option<&[String]>,
    show: usize,
) -> Result<Report, DiffError> {
    let ha = header_of(&mut ta)?;
    let hb = header_of(&mut tb)?;
    let (line_a, line_b) = (ta.line(), tb.line());
    if let Some(only) = only {
        for (t, h, line) in [
            (&ta.file().to_string(), &ha, line_a),
            (&tb.file().to_string(), &hb, line_b),
        ] {
            let missing: Vec<&str> = only.iter().filter(|c| !h.contains(c)).map(String::as_str).collect();
            if !missing.is_empty() {
                return Err(DiffError::MissingRequested {
                    file: t.clone(),
                    line,
                    columns: missing.join(", "),
                });
            }
        }
    }
    let mut report = Report::default();
    let wanted = |c: &String| only.is_none_or(|o| o.contains(c));
    report.only_in_a = ha.iter().filter(|c| wanted(c) && !hb.contains(c)).cloned().collect();
    report.only_in_b = hb.iter().filter(|c| wanted(c) && !ha.contains(c)).cloned().collect();
    let cols: Vec<(String, usize, usize, Kind)> = ha
        .iter()
        .enumerate()
        .filter(|(_, c)| wanted(c))
        .filter_map(|(i, c)| {
            hb.iter()
                .position(|x| x == c)
                .map(|j| (c.clone(), i, j, kind_of(c, tol)))
        })
        .collect();
    report.columns = cols.iter().map(|c| c.0.clone()).collect();
    let mut worst = vec![(0.0f64, 0u64); cols.len()];
    let mut shown_rows = 0;
    loop {
        let got_a = next_row(&mut ta, ha.len(), &ha)?;
        let got_b = next_row(&mut tb, hb.len(), &hb)?;
        report.rows_a += u64::from(got_a);
        report.rows_b += u64::from(got_b);
        if !(got_a && got_b) {
            // Count the rest of the longer table.
            while got_a && next_row(&mut ta, ha.len(), &ha)? {
                report.rows_a += 1;
            }
            while got_b && next_row(&mut tb, hb.len(), &hb)? {
                report.rows_b += 1;
            }
            break;
        }
        let mut row_differs = false;
        for (k, (name, i, j, kind)) in cols.iter().enumerate() {
            let (x, y) = (ta.field_text(*i), tb.field_text(*j));
            let dev = deviation(*kind, &x, &y);
            let bad = match dev {
                Some(d) => {
                    worst[k].0 = worst[k].0.max(d);
                    d > tolerance(*kind)
                }
                None => true,
            };
            if bad {
                worst[k].1 += 1;
                row_differs = true;
                if shown_rows < show {
                    report.first.push(CellDiff {
                        line_a: ta.line(),
                        line_b: tb.line(),
                        column: name.clone(),
                        a: x,
                        b: y,
                        deviation: dev,
                    });
                }
            }
        }
        if row_differs {
            report.rows_differing += 1;
            shown_rows += 1;
        }
    }
    report.per_column = cols
        .iter()
        .zip(worst)
        .map(|((name, _, _, kind), (dev, n))| (name.clone(), dev, tolerance(*kind), n))
        .collect();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: Tolerances = Tolerances {
        m: 1e-4,
        deg: 0.01,
        other: 1e-9,
    };

    fn table(text: &str) -> CsvInput<&[u8]> {
        CsvInput::new(text.as_bytes(), "t.csv".into(), b',')
    }

    fn cmp(a: &str, b: &str) -> Report {
        compare(table(a), table(b), &TOL, None, 5).unwrap()
    }

    #[test]
    fn angles_compare_modulo_a_turn_and_lengths_within_tolerance() {
        let a = "x_m,t_deg,r_rad,flags\n1.00000,179.999,3.14159,a;b\n";
        let b = "x_m,t_deg,r_rad,flags\n1.00005,-179.999,-3.14159,b;a\n";
        assert!(cmp(a, b).agree(), "{:?}", cmp(a, b));
        let c = "x_m,t_deg,r_rad,flags\n1.0002,179.999,3.14159,a;b\n";
        let r = cmp(a, c);
        assert!(!r.agree());
        assert_eq!(r.first[0].column, "x_m");
        assert!((r.first[0].deviation.unwrap() - 0.0002).abs() < 1e-12);
    }

    #[test]
    fn labels_statuses_flags_and_empties_are_exact() {
        let a = "shoulder,status,flags,x_m\nright,ok,,\n";
        for b in [
            "shoulder,status,flags,x_m\nleft,ok,,\n",
            "shoulder,status,flags,x_m\nright,flagged,,\n",
            "shoulder,status,flags,x_m\nright,ok,joint_limit,\n",
            "shoulder,status,flags,x_m\nright,ok,,0.0\n",
        ] {
            assert!(!cmp(a, b).agree(), "{b}");
        }
    }

    #[test]
    fn row_counts_and_columns_must_match() {
        let r = cmp("x_m\n1\n2\n", "x_m\n1\n");
        assert_eq!((r.rows_a, r.rows_b), (2, 1));
        assert!(!r.agree());
        let r = cmp("x_m,y_m\n1,2\n", "x_m\n1\n");
        assert_eq!(r.only_in_a, vec!["y_m".to_string()]);
        assert!(!r.agree());
        let only = vec!["x_m".to_string()];
        assert!(
            compare(table("x_m,y_m\n1,2\n"), table("x_m\n1\n"), &TOL, Some(&only), 5)
                .unwrap()
                .agree()
        );
        let only = vec!["y_m".to_string()];
        let e = compare(table("x_m,y_m\n1,2\n"), table("x_m\n1\n"), &TOL, Some(&only), 5).unwrap_err();
        assert!(matches!(e, DiffError::MissingRequested { .. }), "{e}");
    }

    #[test]
    fn a_deviation_that_is_not_a_number_is_a_difference() {
        for col in ["x_m", "t_deg", "n"] {
            let r = cmp(&format!("{col}\n1.7e308\n"), &format!("{col}\n-1.7e308\n"));
            assert!(!r.agree(), "{col}");
        }
    }

    #[test]
    fn malformed_tables_are_trouble_not_differences() {
        let t = |a: &str, b: &str| compare(table(a), table(b), &TOL, None, 5).unwrap_err().to_string();
        assert!(t("x_m,x_m\n1,1\n", "x_m\n1\n").contains("appears twice"));
        assert!(t("x_m,y_m\n1\n", "x_m,y_m\n1,2\n").starts_with("t.csv:2:2: row has 1 fields"));
        assert!(t("x_m\n1\n", "x_m\n1,2\n").starts_with("t.csv:2:2: row has 2 fields"));
    }

    #[test]
    fn the_report_names_the_first_rows_and_the_worst_deviation() {
        let a = "time_s,theta1_deg\n0,10\n1,20\n2,30\n";
        let b = "time_s,theta1_deg\n0,10\n1,20.5\n2,31\n";
        let r = cmp(a, b);
        assert_eq!(r.rows_differing, 2);
        let text = r.render("a.csv", "b.csv");
        assert!(text.contains("line 3 theta1_deg: \"20\" vs \"20.5\""), "{text}");
        assert!(text.contains("theta1_deg: 1.000000 (0.01; 2)"), "{text}");
    }
}
