//! `ulmd diff A B`: compare two trajectory CSVs for CI regression.

use std::fs::File;
use std::io::{self, BufReader, Read};

use anyhow::{Context, Result};

use super::usage;

use super::Done;
use crate::cli::DiffArgs;
use crate::diff::{Tolerances, compare};

fn open(path: &str) -> Result<Box<dyn Read>> {
    if path == "-" {
        Ok(Box::new(io::stdin()))
    } else {
        Ok(Box::new(BufReader::new(
            File::open(path).with_context(|| format!("cannot read {path}"))?,
        )))
    }
}

pub fn run(args: &DiffArgs) -> Result<Done> {
    if args.a == "-" && args.b == "-" {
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
    let name = |p: &str| if p == "-" { "<stdin>".to_string() } else { p.to_string() };
    let report = compare(open(&args.a)?, open(&args.b)?, &tol, only.as_deref(), args.show)
        .with_context(|| format!("cannot compare {} and {}", name(&args.a), name(&args.b)))?;
    if let Some(only) = &only {
        let missing: Vec<&String> = only
            .iter()
            .filter(|c| !report.columns.contains(c) && !report.only_in_a.contains(c) && !report.only_in_b.contains(c))
            .collect();
        if !missing.is_empty() {
            usage!(
                "--columns: {} in neither table",
                missing.iter().map(|c| c.as_str()).collect::<Vec<_>>().join(", ")
            );
        }
    }
    super::print(report.render(&name(&args.a), &name(&args.b)).as_bytes())?;
    Ok(if report.agree() { Done::Success } else { Done::Differ })
}
