//! `ulmd sample`: one sample from the command line, laid out like the paper's Figure 18:
//! the receivers' counts, what each corner's MU produced (environment frame, like C1…C8),
//! the selected points (base frame) and the joints with their labels.

use std::fmt::Write as _;

use anyhow::Result;

use super::usage;

use crate::cli::{SampleArgs, SampleFormat};
use crate::input::Source;
use crate::rig::{RECEIVERS, Rig};
use crate::select::{Outcome, Start, Tracker, observe};
use crate::sensor::Ranges;
use crate::sensor::{Counts, TEMPERATURE_RANGE_C};
use crate::stages::average::ArrayFix;
use crate::stages::{Sample, Solved, solve};
use crate::table::Format;
use crate::trajectory::{Layout, Row, Table};

fn mm(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{:.1}", x * 1000.0))
}

/// Why an array has no fix, in words: which receivers were blocked, or that the ranges of
/// every usable triple disagree. Empty when it has one.
fn why_no_fix(rig: &Rig, ranges: &Ranges, fix: &ArrayFix) -> String {
    if fix.fix.is_some() {
        return String::new();
    }
    let blocked: Vec<String> = (0..RECEIVERS)
        .filter(|&k| ranges.0[k].is_none())
        .map(|k| (k + 1).to_string())
        .collect();
    if blocked.len() == RECEIVERS {
        return ": every receiver is blocked (no echo)".to_string();
    }
    let usable = rig
        .geometry
        .all_triples()
        .filter(|t| t.receivers.iter().all(|&k| ranges.0[k].is_some()))
        .count();
    if usable == 0 {
        format!(
            ": receivers {} are blocked; no corner has two of its neighbours left",
            blocked.join(", ")
        )
    } else {
        format!(": the ranges of all {usable} usable triples disagree beyond the tolerance")
    }
}

/// One sample, solved on its own: its stage outputs, selection outcome and row.
fn solve_one(rig: &Rig, start: Start, sample: &Sample) -> (Solved, Outcome, Row) {
    let solved = solve(rig, sample);
    let mut tracker = Tracker::new(rig, start);
    let mut outcomes = Vec::with_capacity(1);
    tracker.push(&observe(rig, sample, &solved), &mut outcomes);
    tracker.finish(&mut outcomes);
    let outcome = outcomes.first().copied().unwrap_or(Outcome::NoWristFix);
    let row = Row::new(rig, sample, &solved, &outcome);
    (solved, outcome, row)
}

pub fn run(args: &SampleArgs) -> Result<()> {
    let rig = super::load_rig(&args.rig)?;
    let start = Start::Configuration(args.start);
    let format = match args.format {
        SampleFormat::Figure18 => None,
        SampleFormat::Csv => Some(Format::Csv),
        SampleFormat::Tsv => Some(Format::Tsv),
        SampleFormat::Jsonl => Some(Format::Jsonl),
    };
    if let Some(path) = &args.input {
        let Some(format) = format else {
            usage!("--input gives a table: add --format csv, tsv or jsonl");
        };
        if args.temp_c.is_some() || args.theta6_deg.is_some() {
            usage!("with --input, the temperature and θ6 come from the log's columns");
        }
        let layout = Layout::new(Table::Combined, args.units.units(), format);
        let mut out = super::Chunked(Vec::new());
        layout.header(&mut out.0);
        let mut reader = crate::log::open(&Source::from_arg(path), &rig, false)?;
        let mut samples = Vec::new();
        while reader.read_block(&mut samples, 1024)? > 0 {
            for s in samples.drain(..) {
                layout.row(&mut out.0, &solve_one(&rig, start, &s).2);
            }
            out.maybe_flush()?;
        }
        return out.done();
    }
    let temp_c = args.temp_c.unwrap_or(rig.sensor.temperature_c);
    if !TEMPERATURE_RANGE_C.contains(&temp_c) {
        usage!("--temp-c must be within -100 to 200 °C, found {temp_c}");
    }
    let (Some(wrist), Some(tool)) = (args.wrist, args.tool) else {
        usage!("give --wrist and --tool, or --input");
    };
    let sample = Sample {
        time_s: 0.0,
        temp_c,
        wrist: Counts(wrist),
        tool: Counts(tool),
        theta6_rad: args.theta6_deg.map(f64::to_radians),
        rh_pct: None,
    };
    let (solved, outcome, row) = solve_one(&rig, start, &sample);
    if let Some(format) = format {
        let layout = Layout::new(Table::Combined, args.units.units(), format);
        let mut out = Vec::new();
        layout.header(&mut out);
        layout.row(&mut out, &row);
        return super::print(&out);
    }

    let mut s = String::new();
    let rule = "-".repeat(78);
    s += "*** The Ultrasonic Position Measurement System ***\n\n";
    let _ = writeln!(
        s,
        "{rule}\n Receivers Data   (temperature {temp_c:.2} °C; 0 = no echo)\n{rule}"
    );
    s += "        ";
    for k in 1..=RECEIVERS {
        let _ = write!(s, "{:>8}", format!("Rcvr #{k}"));
    }
    s += "\n";
    for (name, counts, ranges) in [
        ("Wrist", &wrist, &solved.wrist_ranges),
        ("Tool", &tool, &solved.tool_ranges),
    ] {
        let _ = write!(s, "{name:<8}");
        for n in counts {
            let _ = write!(s, "{n:>8}");
        }
        let _ = write!(s, "\n{:<8}", "  mm");
        for r in ranges.0 {
            let _ = write!(s, "{:>8}", mm(r));
        }
        s += "\n";
    }
    let _ = writeln!(
        s,
        "\n{rule}\n End-Effector Positions (mm, environment frame: each corner's MU)\n{rule}"
    );
    let _ = writeln!(
        s,
        "{:<6}{:>27}{:>9}   {:>27}{:>9}",
        "", "wrist array  X    Y    Z", "triples", "tool array  X    Y    Z", "triples"
    );
    for (k, c) in solved.corners.iter().enumerate() {
        let fmt = |m: Option<nalgebra::Vector3<f64>>| match m {
            Some(p) => format!("{:>9.1}{:>9.1}{:>9.1}", p.x * 1000.0, p.y * 1000.0, p.z * 1000.0),
            None => format!("{:>9}{:>9}{:>9}", "-", "-", "-"),
        };
        let _ = writeln!(
            s,
            "C{} >  {}{:>9}   {}{:>9}",
            k + 1,
            fmt(c.wrist.mean_m()),
            c.wrist.used,
            fmt(c.tool.mean_m()),
            c.tool.used
        );
    }
    let _ = writeln!(s, "\n{rule}\n Selected Values (mm, robot base frame)\n{rule}");
    let v = |p: Option<nalgebra::Vector3<f64>>| match p {
        Some(p) => format!("{:>9.1}{:>9.1}{:>9.1}", p.x * 1000.0, p.y * 1000.0, p.z * 1000.0),
        None => "   no fix".to_string(),
    };
    let _ = writeln!(
        s,
        "Wrist Q   {}   ({} triples, spread {} mm){}",
        v(row.wrist_m),
        row.wrist_triples,
        mm(row.wrist_spread_m),
        why_no_fix(&rig, &solved.wrist_ranges, &solved.averaged.wrist)
    );
    let _ = writeln!(
        s,
        "Tool  P1  {}   ({} triples, spread {} mm){}",
        v(row.tool_m),
        row.tool_triples,
        mm(row.tool_spread_m),
        why_no_fix(&rig, &solved.tool_ranges, &solved.averaged.tool)
    );
    let _ = writeln!(s, "\n{rule}\n Joint Positions (degs)\n{rule}");
    for (k, t) in row.theta_rad.iter().enumerate() {
        let _ = writeln!(
            s,
            "Joint #{} = {}",
            k + 1,
            t.map_or("-".to_string(), |t| format!("{:.2}", t.to_degrees()))
        );
    }
    if let Some(e) = row.euler_rad {
        let _ = writeln!(
            s,
            "Euler     phi {:.2}  gamma {:.2}  psi {:.2}",
            e[0].to_degrees(),
            e[1].to_degrees(),
            e[2].to_degrees()
        );
    }
    let label = |x: Option<&str>| x.unwrap_or("-").to_string();
    let _ = writeln!(
        s,
        "Config    {}, {}, {}",
        label(row.shoulder.map(|x| x.as_str())),
        label(row.elbow.map(|x| x.as_str())),
        label(row.wrist.map(|x| x.as_str()))
    );
    let _ = writeln!(s, "Status    {}   {}", row.status.as_str(), row.flags);
    if let Outcome::Unreachable(u) = outcome {
        let _ = writeln!(s, "          {u}");
    }
    super::print(s.as_bytes())?;
    Ok(())
}
