//! `ulmd plot`: the pictures hold what they promise. The SVG is parsed as XML and read
//! for its series (polylines by colour), shaded stretches (rects by colour, placed on
//! the time axis by the tick labels), titles, axis labels and legends; the PNG is
//! decoded for its size and colours. Errors exit 1 (a table) or 2 (usage), and leave an
//! existing picture as it was.

use std::path::{Path, PathBuf};

use super::common::{ok, path_str, scratch, ulmd};

fn fixture(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
        .to_str()
        .unwrap()
        .to_string()
}

/// The colours the figure uses (src/plot/layout.rs), as SVG writes them.
const WRIST: &str = "#1F77B4";
const TOOL: &str = "#FF7F0E";
const JOINT: &str = "#2CA02C";
const WRIST_2: &str = "#0A1E46";
const JOINT_2: &str = "#003C00";
const NO_FIX: &str = "#D62728";
const FLAGGED: &str = "#FFAA1E";
const BLOCKED_BOTH: &str = "#6E6E6E";

#[derive(Debug)]
struct Text {
    x: f64,
    y: f64,
    text: String,
}

#[derive(Debug)]
struct Poly {
    stroke: String,
    points: Vec<(f64, f64)>,
}

#[derive(Debug)]
struct Rect {
    x: f64,
    y: f64,
    w: f64,
    h: f64,
    fill: String,
}

/// What an SVG holds, read with an XML parser.
#[derive(Debug)]
struct Svg {
    width: f64,
    height: f64,
    texts: Vec<Text>,
    polys: Vec<Poly>,
    rects: Vec<Rect>,
}

impl Svg {
    fn parse(bytes: &[u8]) -> Svg {
        let text = std::str::from_utf8(bytes).expect("the SVG is UTF-8");
        let doc = roxmltree::Document::parse(text).expect("the SVG is well-formed XML");
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "svg");
        let num = |n: roxmltree::Node, a: &str| -> f64 {
            let v: f64 = n
                .attribute(a)
                .unwrap_or_else(|| panic!("<{}> has {a}", n.tag_name().name()))
                .parse()
                .unwrap();
            assert!(v.is_finite(), "{a} = {v}");
            v
        };
        let mut svg = Svg {
            width: num(root, "width"),
            height: num(root, "height"),
            texts: Vec::new(),
            polys: Vec::new(),
            rects: Vec::new(),
        };
        for n in root.descendants().filter(|n| n.is_element()) {
            match n.tag_name().name() {
                "text" => svg.texts.push(Text {
                    x: num(n, "x"),
                    y: num(n, "y"),
                    text: n.text().unwrap_or_default().trim().to_string(),
                }),
                "polyline" => svg.polys.push(Poly {
                    stroke: n.attribute("stroke").unwrap_or_default().to_string(),
                    points: n
                        .attribute("points")
                        .unwrap()
                        .split_whitespace()
                        .map(|p| {
                            let (x, y) = p.split_once(',').unwrap();
                            (x.parse().unwrap(), y.parse().unwrap())
                        })
                        .collect(),
                }),
                "rect" => svg.rects.push(Rect {
                    x: num(n, "x"),
                    y: num(n, "y"),
                    w: num(n, "width"),
                    h: num(n, "height"),
                    fill: n.attribute("fill").unwrap_or_default().to_string(),
                }),
                _ => {}
            }
        }
        svg
    }

    fn has_text(&self, s: &str) -> bool {
        self.texts.iter().any(|t| t.text == s)
    }

    fn assert_texts(&self, wants: &[&str]) {
        for w in wants {
            assert!(
                self.has_text(w),
                "no text {w:?} in {:?}",
                self.texts.iter().map(|t| &t.text).collect::<Vec<_>>()
            );
        }
    }

    /// The data lines of one colour: polylines of more than two points (a legend swatch
    /// has two).
    fn lines(&self, stroke: &str) -> Vec<&Poly> {
        self.polys
            .iter()
            .filter(|p| p.stroke == stroke && p.points.len() > 2)
            .collect()
    }

    /// Shaded stretches of one colour, without the legend's swatch (20 pixels wide, at
    /// the top).
    fn shades(&self, fill: &str) -> Vec<&Rect> {
        self.rects.iter().filter(|r| r.fill == fill && r.y > 90.0).collect()
    }

    /// The time at pixel x on the axis under a shaded stretch: from the two nearest tick
    /// labels just below its bottom.
    fn time_at(&self, r: &Rect, x: f64) -> f64 {
        let bottom = r.y + r.h;
        let mut ticks: Vec<(f64, f64)> = self
            .texts
            .iter()
            .filter(|t| t.y > bottom && t.y < bottom + 20.0)
            .filter_map(|t| Some((t.x, t.text.parse::<f64>().ok()?)))
            .collect();
        ticks.sort_by(|a, b| (a.0 - x).abs().total_cmp(&(b.0 - x).abs()));
        let (a, b) = (ticks[0], ticks[1]);
        a.1 + (x - a.0) * (b.1 - a.1) / (b.0 - a.0)
    }
}

fn plot(args: &[&str]) -> Vec<u8> {
    let out = ulmd(&[&["plot"], args].concat(), None);
    assert!(
        out.status.success(),
        "ulmd plot {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let o = args.iter().position(|a| *a == "-o").unwrap();
    std::fs::read(args[o + 1]).unwrap()
}

fn out_path(dir: &Path, name: &str) -> PathBuf {
    dir.join(name)
}

#[test]
fn a_run_over_its_truth_has_every_panel_series_and_legend() {
    let dir = scratch("plot-overlay");
    let o = out_path(&dir, "sweep.svg");
    let (exp, truth) = (fixture("clean_sweep/expected.csv"), fixture("clean_sweep/truth.csv"));
    let svg = Svg::parse(&plot(&[&exp, &truth, "-o", path_str(&o)]));
    assert!(
        svg.width == 1500.0 && svg.height > 1000.0,
        "{} x {}",
        svg.width,
        svg.height
    );
    svg.assert_texts(&[
        "Trajectory: expected.csv vs truth.csv",
        "x of Q and P1 against time",
        "y of Q and P1 against time",
        "z of Q and P1 against time",
        "Path of the wrist centre Q on the x–y plane",
        "Path of the wrist centre Q on the x–z plane",
        "θ1 against time",
        "θ6 against time",
        "time (s)",
        "x (m)",
        "z (m)",
        "θ1 (°)",
        "θ6 (°)",
        "wrist centre Q (expected.csv)",
        "tool point P1 (expected.csv)",
        "joint angles θ1…θ6 (expected.csv)",
        "wrist centre Q (truth.csv)",
        "tool point P1 (truth.csv)",
        "joint angles θ1…θ6 (truth.csv)",
    ]);
    // A clean sweep has no gaps: one line per series. The wrist: x, y, z against time and
    // the two paths; the tool: x, y, z; the joints: six. The same again for the truth.
    assert_eq!(svg.lines(WRIST).len(), 5);
    assert_eq!(svg.lines(TOOL).len(), 3);
    assert_eq!(svg.lines(JOINT).len(), 6);
    assert_eq!(svg.lines(WRIST_2).len(), 5);
    assert_eq!(svg.lines(JOINT_2).len(), 6);
    // Each line holds every row (100 rows, no thinning at this size).
    for l in svg.lines(JOINT) {
        assert_eq!(l.points.len(), 100);
    }
    // Nothing is flagged in a clean sweep.
    assert!(svg.shades(NO_FIX).is_empty() && svg.shades(FLAGGED).is_empty());
}

#[test]
fn the_reach_demo_shades_and_names_its_trouble_and_its_lines_have_gaps() {
    let dir = scratch("plot-reach");
    let o = out_path(&dir, "reach.svg");
    let svg = Svg::parse(&plot(&[&fixture("reach/expected.csv"), "-o", path_str(&o)]));
    // 73 no_fix rows (1.6 s to 3.4 s) and 10 flagged (elbow_singular) in the fixture.
    svg.assert_texts(&[
        "Trajectory: expected.csv",
        "no_fix: unreachable (73 rows)",
        "flagged: elbow_singular, reacquired (11 rows)",
        "no_fix",
    ]);
    // One no_fix stretch in each of the nine panels against time.
    let shades = svg.shades(NO_FIX);
    assert_eq!(shades.len(), 9, "{shades:?}");
    for r in &shades {
        let (t0, t1) = (svg.time_at(r, r.x), svg.time_at(r, r.x + r.w));
        assert!((t0 - 1.5875).abs() < 0.02 && (t1 - 3.4125).abs() < 0.02, "{t0} {t1}");
    }
    assert!(!svg.shades(FLAGGED).is_empty());
    // The no_fix rows are a gap: every line against time breaks in two.
    assert_eq!(svg.lines(JOINT).len(), 12);
    // A table of one kind has no suffixes in its legend.
    assert!(svg.has_text("wrist centre Q") && !svg.texts.iter().any(|t| t.text.contains("(expected.csv)")));
}

#[test]
fn a_configuration_change_is_marked() {
    let dir = scratch("plot-config");
    let o = out_path(&dir, "crossing.svg");
    let svg = Svg::parse(&plot(&[&fixture("wrist_crossing/truth.csv"), "-o", path_str(&o)]));
    svg.assert_texts(&["configuration change", "wrist noflip→flip"]);
    // A truth table has no status or flags: nothing shaded.
    assert!(svg.shades(NO_FIX).is_empty() && svg.shades(FLAGGED).is_empty());
}

#[test]
fn a_count_log_shows_each_receiver_and_its_blocked_window() {
    let dir = scratch("plot-blocked");
    let log = dir.join("log.csv");
    ok(
        &[
            "simulate",
            "--duration-s",
            "4",
            "--rate-hz",
            "20",
            "--block",
            "3@1.0-2.0",
            "-o",
            path_str(&log),
        ],
        None,
    );
    let o = out_path(&dir, "log.svg");
    let svg = Svg::parse(&plot(&[path_str(&log), "-o", path_str(&o)]));
    svg.assert_texts(&[
        "Receiver counts: log.csv",
        "Receiver 1",
        "Receiver 8",
        "count",
        "time (s)",
        "wrist array",
        "tool array",
        "both arrays blocked",
        "blocked",
    ]);
    // Eight receivers, two arrays each; receiver 3's lines break at the window.
    assert_eq!(svg.lines(WRIST).len(), 9);
    assert_eq!(svg.lines(TOOL).len(), 9);
    // One shaded window, over rows 1.0 s to 2.0 s (half a sample either side).
    let shades = svg.shades(BLOCKED_BOTH);
    assert_eq!(shades.len(), 1, "{shades:?}");
    let r = shades[0];
    let (t0, t1) = (svg.time_at(r, r.x), svg.time_at(r, r.x + r.w));
    assert!((t0 - 0.975).abs() < 0.02 && (t1 - 2.025).abs() < 0.02, "{t0} {t1}");
    // Receiver 3 is the left panel of the second row: below receiver 1's title.
    let title_y = |s: &str| svg.texts.iter().find(|t| t.text == s).unwrap().y;
    assert!(r.y > title_y("Receiver 3") && r.y + r.h < title_y("Receiver 5"));
    assert!(r.x + r.w < svg.width / 2.0);
}

#[test]
fn the_shipped_blocked_fixture_shows_receivers_3_6_7_and_1() {
    let dir = scratch("plot-fig19");
    let o = out_path(&dir, "fig19.svg");
    let svg = Svg::parse(&plot(&[&fixture("blocked/log.csv"), "-o", path_str(&o)]));
    // 3, 6 and 7 for 1.0–2.5 s and 1 for 3.5–4.0 s (fixtures/README.md).
    let shades = svg.shades(BLOCKED_BOTH);
    assert_eq!(shades.len(), 4);
    let mut windows: Vec<(i64, i64)> = shades
        .iter()
        .map(|r| {
            let (a, b) = (svg.time_at(r, r.x), svg.time_at(r, r.x + r.w));
            ((a * 10.0).round() as i64, (b * 10.0).round() as i64)
        })
        .collect();
    windows.sort();
    assert_eq!(windows, [(10, 25), (10, 25), (10, 25), (35, 40)]);
}

#[test]
fn a_png_decodes_at_the_svgs_size_with_the_figures_colours() {
    let dir = scratch("plot-png");
    let (png, svg) = (dir.join("reach.png"), dir.join("reach.svg"));
    let args = |o: &Path| {
        vec![
            fixture("reach/expected.csv"),
            fixture("reach/truth.csv"),
            "-o".to_string(),
            o.to_str().unwrap().to_string(),
        ]
    };
    let a: Vec<String> = args(&png);
    let bytes = plot(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let b: Vec<String> = args(&svg);
    let svg = Svg::parse(&plot(&b.iter().map(String::as_str).collect::<Vec<_>>()));
    let decoder = png::Decoder::new(std::io::Cursor::new(&bytes));
    let mut reader = decoder.read_info().expect("a PNG header");
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).expect("PNG image data");
    assert_eq!((f64::from(info.width), f64::from(info.height)), (svg.width, svg.height));
    assert_eq!((info.width, info.color_type), (1500, png::ColorType::Rgb));
    let pixels: Vec<[u8; 3]> = buf[..info.buffer_size()]
        .chunks(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let count = |rgb: [u8; 3]| pixels.iter().filter(|p| **p == rgb).count();
    // The measured wrist and joint lines, and the no_fix shading (red at 30% on white).
    assert!(count([31, 119, 180]) > 2000, "wrist blue: {}", count([31, 119, 180]));
    assert!(count([44, 160, 44]) > 2000, "joint green: {}", count([44, 160, 44]));
    let shade = pixels
        .iter()
        .filter(|p| p[0] > 230 && (170..200).contains(&p[1]) && (170..200).contains(&p[2]))
        .count();
    assert!(shade > 50_000, "no_fix shading: {shade}");
}

#[test]
fn the_same_input_gives_the_same_bytes() {
    let dir = scratch("plot-determinism");
    for ext in ["svg", "png"] {
        let (a, b) = (dir.join(format!("a.{ext}")), dir.join(format!("b.{ext}")));
        let log = fixture("blocked/log.csv");
        let x = plot(&[&log, "-o", path_str(&a)]);
        let y = plot(&[&log, "-o", path_str(&b)]);
        assert!(x == y, "{ext} differs between two runs");
    }
}

#[test]
fn units_and_stdin_follow_the_table() {
    let dir = scratch("plot-units");
    let table = ok(
        &[
            "run",
            &fixture("clean_sweep/log.csv"),
            "--units",
            "mm",
            "--angles",
            "rad",
        ],
        None,
    );
    let o = dir.join("mm.svg");
    let out = ulmd(&["plot", "-", "-o", path_str(&o)], Some(table.as_bytes()));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = Svg::parse(&std::fs::read(&o).unwrap());
    svg.assert_texts(&["Trajectory: stdin", "x (mm)", "θ3 (rad)"]);
    // A table in TSV (as `fk --format tsv` writes) is read by its header's tabs.
    let tsv = std::fs::read_to_string(fixture("reach/expected.csv"))
        .unwrap()
        .replace(',', "\t");
    let o = dir.join("tsv.svg");
    let out = ulmd(&["plot", "-", "-o", path_str(&o)], Some(tsv.as_bytes()));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = Svg::parse(&std::fs::read(&o).unwrap());
    svg.assert_texts(&["no_fix: unreachable (73 rows)", "θ6 (°)"]);
    // Gzip is read by its bytes, whatever the name.
    let gz = dir.join("log.dat");
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut enc, &std::fs::read(fixture("blocked/log.csv")).unwrap()).unwrap();
    std::fs::write(&gz, enc.finish().unwrap()).unwrap();
    let o = dir.join("gz.svg");
    let svg = Svg::parse(&plot(&[path_str(&gz), "-o", path_str(&o)]));
    assert_eq!(svg.shades(BLOCKED_BOTH).len(), 4);
}

/// Runs a plot that must fail: (exit code, stderr); the picture is not written.
fn fails(args: &[&str], stdin: Option<&[u8]>) -> (i32, String) {
    let out = ulmd(&[&["plot"], args].concat(), stdin);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.status.success(), "ulmd plot {args:?} succeeded");
    (out.status.code().unwrap(), err)
}

#[test]
fn errors_exit_1_for_tables_and_2_for_usage_and_leave_the_old_picture() {
    let dir = scratch("plot-errors");
    let o = dir.join("old.svg");
    std::fs::write(&o, "old").unwrap();
    let out = path_str(&o);
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };

    let missing = dir.join("missing.csv");
    let (code, err) = fails(&[path_str(&missing), "-o", out], None);
    assert_eq!(code, 1);
    assert!(err.contains("missing.csv: cannot read"), "{err}");

    let (code, err) = fails(&[&write("nothing.csv", "a,b\n1,2\n"), "-o", out], None);
    assert_eq!(code, 1);
    assert!(err.contains("nothing.csv:1: no plottable columns"), "{err}");

    let (code, err) = fails(&[&write("empty.csv", ""), "-o", out], None);
    assert_eq!(code, 1);
    assert!(err.contains("empty.csv: the file is empty"), "{err}");

    let (code, err) = fails(&[&write("header.csv", "time_s,theta1_deg\n"), "-o", out], None);
    assert_eq!(code, 1);
    assert!(err.contains("header.csv: no rows after the header"), "{err}");

    let (code, err) = fails(
        &[&write("bad.csv", "time_s,theta1_deg\n0,1\n0.1,abc\n"), "-o", out],
        None,
    );
    assert_eq!(code, 1);
    assert!(err.contains("bad.csv:3:2: column \"theta1_deg\""), "{err}");

    let (code, err) = fails(
        &[&fixture("reach/expected.csv"), "-o", path_str(&dir.join("x.jpg"))],
        None,
    );
    assert_eq!(code, 2);
    assert!(err.contains("x.jpg: unknown picture format"), "{err}");
    assert!(!dir.join("x.jpg").exists());

    let (code, err) = fails(&[&fixture("reach/expected.csv"), "-o", "-"], None);
    assert_eq!(code, 2);
    assert!(err.contains(".svg or .png"), "{err}");

    let (code, err) = fails(
        &[&fixture("reach/expected.csv"), &fixture("blocked/log.csv"), "-o", out],
        None,
    );
    assert_eq!(code, 2);
    assert!(err.contains("only tables of one kind can be overlaid"), "{err}");

    let (code, err) = fails(&["-", "-", "-o", out], Some(b""));
    assert_eq!(code, 2);
    assert!(err.contains("stdin"), "{err}");

    let (code, _) = fails(&[&fixture("reach/expected.csv")], None);
    assert_eq!(code, 2, "-o is required");

    // The picture is never written over an input.
    let input = write(
        "table.svg",
        &std::fs::read_to_string(fixture("reach/expected.csv")).unwrap(),
    );
    let (code, err) = fails(&[&input, "-o", &input], None);
    assert_eq!(code, 2);
    assert!(err.contains("both an input and an output"), "{err}");
    assert!(std::fs::read_to_string(&input).unwrap().starts_with("time_s,"));

    assert_eq!(std::fs::read_to_string(&o).unwrap(), "old");
    // No temporary file is left beside it.
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".ulmd-"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn odd_tables_draw_without_nan() {
    let dir = scratch("plot-odd");
    let header = "time_s,wrist_x_m,wrist_y_m,wrist_z_m,theta1_deg,shoulder,elbow,wrist,status,flags";
    let cases = [
        // One row.
        format!("{header}\n0,0.1,0.2,0.3,10,right,above,noflip,ok,\n"),
        // Every field empty but the time.
        format!("{header}\n0,,,,,,,,no_fix,unreachable\n1,,,,,,,,no_fix,unreachable\n"),
        // Empty times, constants, huge values.
        format!("{header}\n,1,1,1,1,,,,,\n1,1,1,1,1,,,,,\n2,1e11,-1e11,0,-1e11,,,,,\n"),
        // One time for every row.
        format!("{header}\n5,1,2,3,4,,,,,\n5,1,2,3,4,,,,,\n"),
    ];
    for (k, text) in cases.iter().enumerate() {
        let p = dir.join(format!("odd{k}.csv"));
        std::fs::write(&p, text).unwrap();
        for ext in ["svg", "png"] {
            let o = dir.join(format!("odd{k}.{ext}"));
            let bytes = plot(&[path_str(&p), "-o", path_str(&o)]);
            if ext == "svg" {
                let s = String::from_utf8(bytes).unwrap();
                assert!(!s.contains("NaN") && !s.contains("inf"), "case {k}");
                Svg::parse(s.as_bytes());
            }
        }
    }
}

#[test]
fn the_readme_pictures_are_what_plot_makes_now() {
    let dir = scratch("plot-readme");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for (inputs, img) in [
        (&["reach/expected.csv", "reach/truth.csv"][..], "reach.svg"),
        (&["blocked/log.csv"][..], "blocked.svg"),
    ] {
        let o = dir.join(img);
        let mut args: Vec<String> = inputs.iter().map(|i| format!("fixtures/{i}")).collect();
        args.extend(["-o".to_string(), o.to_str().unwrap().to_string()]);
        // Run from the repository, so the title names the files as the README's command does.
        let out = std::process::Command::new(super::common::bin())
            .arg("plot")
            .args(&args)
            .current_dir(root)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let shipped = std::fs::read(root.join("docs/img").join(img)).unwrap();
        assert!(
            std::fs::read(&o).unwrap() == shipped,
            "docs/img/{img} is not what `ulmd plot` makes now; regenerate it with: ulmd plot {} -o docs/img/{img}",
            args[..inputs.len()].join(" ")
        );
    }
}

#[test]
fn a_rigs_column_names_delimiter_and_max_count_are_used() {
    let dir = scratch("plot-rig");
    let rig = dir.join("lab.toml");
    std::fs::write(
        &rig,
        "[log]\ndelimiter = \";\"\nwrist = [\"W1\",\"W2\",\"W3\",\"W4\",\"W5\",\"W6\",\"W7\",\"W8\"]\n\
         [sensor]\nmax_count = 7000\n",
    )
    .unwrap();
    let text = std::fs::read_to_string(fixture("clean_sweep/log.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().replace("wrist", "W");
    let log = std::iter::once(header)
        .chain(lines.map(String::from))
        .collect::<Vec<_>>()
        .join("\n")
        .replace(',', ";");
    let o = dir.join("lab.svg");
    let out = ulmd(
        &["plot", "--rig", path_str(&rig), "-", "-o", path_str(&o)],
        Some(log.as_bytes()),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = Svg::parse(&std::fs::read(&o).unwrap());
    svg.assert_texts(&["Receiver counts: stdin", "Receiver 8", "wrist array", "tool array"]);
    // Counts of 7000 and more are no echo for this rig: shaded, where the default rig
    // shades nothing in a clean sweep.
    let shaded = |svg: &Svg| svg.rects.iter().filter(|r| r.y > 90.0 && r.fill != "#FFFFFF").count();
    assert!(shaded(&svg) > 0);
    let o2 = dir.join("default.svg");
    let plain = Svg::parse(&plot(&[&fixture("clean_sweep/log.csv"), "-o", path_str(&o2)]));
    assert_eq!(
        plain.rects.iter().filter(|r| r.y > 90.0 && r.fill != "#FFFFFF").count(),
        0
    );
}
