//! `ulmd diff A B`: compare two trajectory CSVs for CI regression. Exit codes follow
//! diff(1): 0 the same, 1 different, 2 trouble (a usage error, an unreadable or malformed
//! table, a requested column missing).

use anyhow::Result;

use super::{Done, Trouble, usage};
use crate::cli::DiffArgs;
use crate::diff::{Tolerances, compare};
use crate::input::{CsvInput, Source};

pub fn run(args: &DiffArgs) -> Result<Done> {
    let (a, b) = (Source::from_arg(&args.a), Source::from_arg(&args.b));
    if a == Source::Stdin && b == Source::Stdin {
        usage!("only one of the two tables can be stdin");
    }
    for (name, v) in [
        ("--tol-m", args.tol_m),
        ("--tol-deg", args.tol_deg),
        ("--tol-other", args.tol_other),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            usage!("{name} must be zero or positive, found {v}");
        }
    }
    let tol = Tolerances {
        m: args.tol_m,
        deg: args.tol_deg,
        other: args.tol_other,
    };
    let only: Option<Vec<String>> = args
        .columns
        .as_ref()
        .map(|c| c.split(',').map(|s| s.trim().to_string()).collect());
    let compared = (|| -> Result<_> {
        let (ta, tb) = (CsvInput::open(&a, b',')?, CsvInput::open(&b, b',')?);
        Ok(compare(ta, tb, &tol, only.as_deref(), args.show)?)
    })();
    let report = compared.map_err(|e| Trouble(e.context(format!("cannot compare {} and {}", a.name(), b.name()))))?;
    super::print(report.render(&a.name(), &b.name()).as_bytes())?;
    Ok(if report.agree() { Done::Success } else { Done::Differ })
}
