//! Drawing a figure: the one place that speaks plotters.

use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, FontTransform};

use super::layout::{LEGEND_FONT, LEGEND_LINE, LEGEND_SWATCH, TITLE_HEIGHT};
use super::{Figure, ImageFormat, Panel, PlotError, Rgb, Swatch};

/// The font of every text, for layout (both formats) and glyphs (PNG). Embedded, so a
/// picture does not depend on the fonts a machine has, and plotters needs no system
/// font library: DejaVu Sans (assets/fonts/LICENSE-DejaVu.txt).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
/// The SVG's font-family: the font it was laid out with, where a viewer has it.
const FAMILY: &str = "DejaVu Sans, sans-serif";

fn register() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        // Also as plotters' default family, for any text drawn without one.
        [FAMILY, "sans-serif"]
            .iter()
            .all(|name| plotters::style::register_font(name, FontStyle::Normal, FONT).is_ok())
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Draw("the embedded font cannot be read".to_string()))
    }
}

fn err(e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(e.to_string())
}

fn rgb(c: Rgb) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

/// How much of a stretch's colour shows: light, so the lines over it stay legible.
const SHADE: f64 = 0.3;

pub fn render(fig: &Figure, format: ImageFormat) -> Result<Vec<u8>, PlotError> {
    register()?;
    if fig.width == 0 || fig.height == 0 {
        return Err(PlotError::Draw("the figure has no size".to_string()));
    }
    let size = (fig.width, fig.height);
    match format {
        ImageFormat::Svg => {
            let mut s = String::new();
            {
                let root = SVGBackend::with_string(&mut s, size).into_drawing_area();
                draw_figure(&root, fig)?;
                root.present().map_err(err)?;
            }
            Ok(s.into_bytes())
        }
        ImageFormat::Png => {
            let mut buf = vec![0u8; fig.width as usize * fig.height as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
                draw_figure(&root, fig)?;
                root.present().map_err(err)?;
            }
            let mut out = Vec::new();
            {
                let mut enc = png::Encoder::new(&mut out, fig.width, fig.height);
                enc.set_color(png::ColorType::Rgb);
                enc.set_depth(png::BitDepth::Eight);
                let mut w = enc.write_header().map_err(err)?;
                w.write_image_data(&buf).map_err(err)?;
                w.finish().map_err(err)?;
            }
            Ok(out)
        }
    }
}

fn draw_figure<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(err)?;
    let top = TITLE_HEIGHT + LEGEND_LINE * fig.legend.len() as u32 + 8;
    let (head, body) = root.split_vertically(top);
    head.draw(&Text::new(
        fig.title.clone(),
        (16, 10),
        (FAMILY, 22).into_font().color(&BLACK),
    ))
    .map_err(err)?;
    draw_legend(&head, fig)?;
    let mut rest = body;
    for (k, (h, panels)) in fig.rows.iter().enumerate() {
        let row = if k + 1 < fig.rows.len() {
            let (row, below) = rest.split_vertically(*h);
            rest = below;
            row
        } else {
            rest.clone()
        };
        let cells = row.split_evenly((1, panels.len().max(1)));
        for (cell, panel) in cells.iter().zip(panels) {
            draw_panel(cell, panel)?;
        }
    }
    Ok(())
}

fn draw_legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, fig: &Figure) -> Result<(), PlotError> {
    let font = (FAMILY, LEGEND_FONT).into_font().color(&BLACK);
    for (k, line) in fig.legend.iter().enumerate() {
        let y = (TITLE_HEIGHT + LEGEND_LINE * k as u32 + LEGEND_LINE / 2) as i32;
        let mut x = 20i32;
        for e in line {
            let c = rgb(e.color);
            match e.swatch {
                Swatch::Line(w) => area.draw(&PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(w))),
                Swatch::Area => area.draw(&Rectangle::new(
                    [(x, y - 7), (x + 20, y + 7)],
                    c.mix(SHADE * 1.5).filled(),
                )),
                Swatch::Mark => area.draw(&PathElement::new(
                    vec![(x + 10, y - 8), (x + 10, y + 8)],
                    c.stroke_width(2),
                )),
            }
            .map_err(err)?;
            let (w, h) = area.estimate_text_size(&e.label, &font).map_err(err)?;
            area.draw(&Text::new(
                e.label.clone(),
                (x + LEGEND_SWATCH as i32, y - h as i32 / 2),
                font.clone(),
            ))
            .map_err(err)?;
            x += LEGEND_SWATCH as i32 + w as i32 + 22;
        }
    }
    Ok(())
}

/// The least and greatest of some numbers, widened to at least `min_span` and padded.
fn range(values: impl Iterator<Item = f64>, min_span: f64, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    // A span too small for the axis to place ticks in (one row, a constant) is widened.
    let min_span = min_span.max(1e-9).max(lo.abs().max(hi.abs()) * 1e-9);
    if hi - lo < min_span {
        let mid = lo / 2.0 + hi / 2.0;
        lo = mid - min_span / 2.0;
        hi = mid + min_span / 2.0;
    }
    let p = (hi - lo) * pad;
    if p.is_finite() { (lo - p, hi + p) } else { (lo, hi) }
}

/// Tick labels with as many decimals as the axis's step needs, and no more.
fn tick_format(lo: f64, hi: f64, ticks: usize) -> impl Fn(&f64) -> String {
    let step = (hi - lo) / ticks.max(1) as f64;
    let decimals = if step > 0.0 && step.is_finite() {
        (-step.log10().floor()).clamp(0.0, 9.0) as usize
    } else {
        0
    };
    move |v: &f64| {
        let s = format!("{v:.decimals$}");
        // "-0" and "-0.00" are 0.
        if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
            s.trim_start_matches('-').to_string()
        } else {
            s
        }
    }
}

const X_LABEL_AREA: u32 = 40;
const Y_LABEL_AREA: u32 = 70;
const MARGIN: u32 = 10;
const CAPTION: u32 = 26;
const X_TICKS: usize = 8;
const Y_TICKS: usize = 6;

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> Result<(), PlotError> {
    let points = || p.lines.iter().flat_map(|l| l.segments.iter().flatten());
    let span_xs = p.spans.iter().flat_map(|s| [s.x0, s.x1]);
    let mark_xs = p.marks.iter().map(|m| m.x);
    let (x_pad, y_pad) = if p.equal_aspect { (0.06, 0.06) } else { (0.0, 0.08) };
    // A time axis needs no least span (a table of one row gets its stretch's width).
    let x_min_span = if p.equal_aspect { p.min_y_span } else { 1e-6 };
    let xs = || points().map(|q| q.0).chain(span_xs.clone()).chain(mark_xs.clone());
    let (mut x0, mut x1) = range(xs(), x_min_span, x_pad);
    if x1 - x0 <= x_min_span * 1.001 {
        // One x only (one row): a second either side.
        (x0, x1) = range(xs(), 2.0, x_pad);
    }
    let (mut y0, mut y1) = range(points().map(|q| q.1), p.min_y_span, y_pad);
    if p.equal_aspect {
        // Equal scales: the axis with fewer pixels per unit is widened about its middle.
        let (w, h) = area.dim_in_pixel();
        let pw = f64::from(w.saturating_sub(Y_LABEL_AREA + 2 * MARGIN).max(1));
        let ph = f64::from(h.saturating_sub(X_LABEL_AREA + CAPTION + 2 * MARGIN).max(1));
        let (ux, uy) = ((x1 - x0) / pw, (y1 - y0) / ph);
        if ux > uy {
            let (half, mid) = (ux * ph / 2.0, y0 / 2.0 + y1 / 2.0);
            (y0, y1) = (mid - half, mid + half);
        } else {
            let (half, mid) = (uy * pw / 2.0, x0 / 2.0 + x1 / 2.0);
            (x0, x1) = (mid - half, mid + half);
        }
    }
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FAMILY, 15))
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    let (fx, fy) = (tick_format(x0, x1, X_TICKS), tick_format(y0, y1, Y_TICKS));
    chart
        .configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .label_style((FAMILY, 12))
        .axis_desc_style((FAMILY, 13))
        .x_labels(X_TICKS)
        .y_labels(Y_TICKS)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(TRANSPARENT)
        .draw()
        .map_err(err)?;
    // Shading first, so the lines are drawn over it.
    chart
        .draw_series(
            p.spans
                .iter()
                .map(|s| Rectangle::new([(s.x0, y0), (s.x1, y1)], rgb(s.color).mix(SHADE).filled())),
        )
        .map_err(err)?;
    let tag_font = (FAMILY, 11)
        .into_font()
        .color(&BLACK.mix(0.65))
        .pos(Pos::new(HPos::Center, VPos::Top));
    for s in &p.spans {
        let (a, b) = (chart.backend_coord(&(s.x0, y1)), chart.backend_coord(&(s.x1, y1)));
        let (w, _) = area.estimate_text_size(&s.tag, &tag_font).map_err(err)?;
        if !s.tag.is_empty() && (b.0 - a.0) as i64 >= i64::from(w) + 6 {
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((s.x0 / 2.0 + s.x1 / 2.0, y1))
                        + Text::new(s.tag.clone(), (0, 3), tag_font.clone()),
                ))
                .map_err(err)?;
        }
    }
    // Labels run up along their mark, so marks close together keep theirs legible.
    let mark_font = (FAMILY, 11)
        .into_font()
        .transform(FontTransform::Rotate270)
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Bottom));
    for m in &p.marks {
        let style = rgb(m.color).stroke_width(1);
        chart
            .draw_series(std::iter::once(PathElement::new(vec![(m.x, y0), (m.x, y1)], style)))
            .map_err(err)?;
        if !m.label.is_empty() {
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((m.x, y0))
                        + Text::new(
                            m.label.clone(),
                            (-2, -4),
                            TextStyle {
                                color: rgb(m.color).to_backend_color(),
                                ..mark_font.clone()
                            },
                        ),
                ))
                .map_err(err)?;
        }
    }
    for l in &p.lines {
        let style = rgb(l.color).stroke_width(l.width);
        for seg in &l.segments {
            if seg.len() == 1 {
                // A lone sample between gaps: a dot, since a one-point line is invisible.
                chart
                    .draw_series(std::iter::once(Circle::new(seg[0], l.width.max(2), style.filled())))
                    .map_err(err)?;
            } else {
                chart
                    .draw_series(LineSeries::new(seg.iter().copied(), style))
                    .map_err(err)?;
            }
        }
    }
    if p.lines.iter().all(|l| l.segments.is_empty()) {
        chart
            .draw_series(std::iter::once(Text::new(
                "no data",
                (x0 / 2.0 + x1 / 2.0, y0 / 2.0 + y1 / 2.0),
                (FAMILY, 14).into_font().color(&BLACK.mix(0.6)),
            )))
            .map_err(err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_finite_and_never_empty() {
        assert_eq!(range(std::iter::empty(), 1.0, 0.1), (0.0, 1.0));
        let (a, b) = range([5.0].into_iter(), 1.0, 0.0);
        assert_eq!((a, b), (4.5, 5.5));
        let (a, b) = range([1e300, 1e300].into_iter(), 0.0, 0.1);
        assert!(a.is_finite() && b.is_finite() && a < b);
        let (a, b) = range([-1e12, 1e12].into_iter(), 0.0, 0.1);
        assert!(a.is_finite() && b.is_finite() && a < b);
    }

    #[test]
    fn tick_labels_have_the_decimals_the_step_needs() {
        assert_eq!(tick_format(0.0, 8000.0, 6)(&7500.0), "7500");
        assert_eq!(tick_format(0.6, 0.75, 6)(&0.65), "0.65");
        assert_eq!(tick_format(-1.0, 1.0, 6)(&-0.0001), "0.0");
    }
}
