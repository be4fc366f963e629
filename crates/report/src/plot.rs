//! The report's panels: one plotters SVG per plotted quantity, with the summaries of what it
//! plots.

use std::collections::BTreeMap;
use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::Serialize;

use crate::ReportError;
use crate::data::{FlagCount, LandmarkAxis, ReportData, Series};
use crate::stats::{Fit, Summary};
use armcomfort_names::topics;

/// Width of the report's content, px; panels are laid out in columns within it.
pub const CONTENT_WIDTH: u32 = 1360;
/// Space between panels, px.
pub const GAP: u32 = 16;
const FONT: &str = "sans-serif";

/// Joint colours (the tab10 palette): joint `i` has colour `i` in every panel and in the
/// dcl* shading, so a joint is recognisable across the report.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
const INK: RGBColor = RGBColor(34, 34, 34);
const MEASURED: RGBColor = RGBColor(34, 34, 34);
const PREDICTED: RGBColor = RGBColor(214, 39, 40);

/// What a panel shows, embedded in the report next to its SVG.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PanelMeta {
    /// `angle:JOINT`, `torque:JOINT`, `comfort:JOINT`, `dcl_star`, `flags` or
    /// `landmark:NAME:AXIS`.
    pub plot: String,
    /// The panel's title.
    pub title: String,
    /// The unit of its y axis.
    pub unit: &'static str,
    /// The series the panel's `data-n/min/max/mean` attributes summarise.
    pub primary: &'static str,
    /// Every plotted series by name.
    pub series: BTreeMap<&'static str, Summary>,
    #[serde(skip_serializing_if = "Option::is_none")]
    /// Landmark panels: predicted against measured.
    pub fit: Option<Fit>,
    /// dcl* panel: frames per limiting joint.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub limiting_frames: BTreeMap<String, usize>,
    /// Flags panel: frames per flag that occurs.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub flag_frames: BTreeMap<String, usize>,
}

/// One rendered panel.
#[derive(Debug, Clone)]
pub struct Panel {
    pub meta: PanelMeta,
    pub width: u32,
    pub height: u32,
    /// A complete `<svg>` element.
    pub svg: String,
}

/// A titled group of panels laid out in `columns`.
#[derive(Debug, Clone)]
pub struct Section {
    pub id: &'static str,
    pub title: &'static str,
    pub intro: String,
    pub columns: u32,
    pub panels: Vec<Panel>,
}

fn column_width(columns: u32) -> u32 {
    (CONTENT_WIDTH - GAP * (columns - 1)) / columns
}

/// Every section of the report, in reading order.
pub fn sections(data: &ReportData) -> Result<Vec<Section>, ReportError> {
    let joints = data.joint_names();
    let colour = |name: &str| {
        let i = joints.iter().position(|j| j == name).unwrap_or(0);
        PALETTE[i % PALETTE.len()]
    };
    let x = 0.0..data.end_s.max(1e-3);
    let axes = |y: Range<f64>, y_desc: &str| Axes {
        x: x.clone(),
        y,
        y_desc: y_desc.to_string(),
        y_labels: 6,
        y_area: 66,
    };
    let w = column_width(2);
    // An arm of a two-arm file names its own channels.
    let topic = |t: &str| topics::of_arm(t, data.arm.as_deref());
    let mut out = Vec::new();

    let mut panels = Vec::new();
    for j in &data.angles {
        let plot = format!("angle:{}", j.name);
        let summary = Summary::of(j.series.values());
        let c = colour(&j.name);
        let frame = Frame {
            title: j.name.clone(),
            stats: range_text(&summary, "°"),
            legend: vec![(Swatch::Line(c), "joint angle".into())],
        };
        let y = y_range(j.series.values(), &[]);
        let (svg, height) = render(&frame, (w, BODY), &axes(y, "angle (deg)"), |ch| {
            line(ch, &j.series, c, false)
        })
        .map_err(draw_error(&plot))?;
        panels.push(Panel {
            meta: meta(plot, &j.name, "deg", [("angle", summary)]),
            width: w,
            height,
            svg,
        });
    }
    out.push(Section {
        id: "angles",
        title: "Joint angles",
        intro: format!(
            "{}: each joint's angle in degrees.",
            topic(topics::JOINT_ANGLES)
        ),
        columns: 2,
        panels,
    });

    let mut panels = Vec::new();
    for j in &data.torques {
        let plot = format!("torque:{}", j.name);
        let torque = Summary::of(j.torque.values());
        let capacity = Summary::of(j.max_torque.values());
        let c = colour(&j.name);
        let frame = Frame {
            title: j.name.clone(),
            stats: format!(
                "{}; capacity {}",
                range_text(&torque, " N m"),
                range_text(&capacity, " N m")
            ),
            legend: vec![
                (Swatch::Line(c), "net torque".into()),
                (Swatch::Band(c), "± capacity (max_torque)".into()),
            ],
        };
        // The axis fits the torque so that small torques stay readable; the capacity band is
        // clipped to it (a band filling the panel means the capacity is off the scale).
        let y = y_range(j.torque.values(), &[0.0]);
        let (svg, height) = render(&frame, (w, BODY), &axes(y.clone(), "torque (N m)"), |ch| {
            band(ch, &j.max_torque, c, &y)?;
            line(ch, &j.torque, c, false)
        })
        .map_err(draw_error(&plot))?;
        panels.push(Panel {
            meta: meta(
                plot,
                &j.name,
                "N m",
                [("torque", torque), ("max_torque", capacity)],
            ),
            width: w,
            height,
            svg,
        });
    }
    out.push(Section {
        id: "torques",
        title: "Joint torques",
        intro: format!(
            "{}: net joint torque from inverse dynamics (N m). The band is ± max_torque, the capacity of the muscle group acting in the torque's direction at that posture (so it jumps where the torque changes sign); the axis fits the torque and clips the band.",
            topic(topics::JOINT_TORQUES)
        ),
        columns: 2,
        panels,
    });

    let mut panels = Vec::new();
    for j in &data.discomfort {
        let plot = format!("comfort:{}", j.name);
        let summary = Summary::of(j.series.values());
        let c = colour(&j.name);
        let y = y_range(j.series.values(), &[0.0]);
        let mut legend = vec![(Swatch::Line(c), "discomfort dcl = |τ| / τmax".to_string())];
        if y.contains(&1.0) {
            legend.push((Swatch::Dashed(INK), "capacity (dcl = 1)".into()));
        }
        let frame = Frame {
            title: j.name.clone(),
            stats: range_text(&summary, ""),
            legend,
        };
        let (svg, height) = render(&frame, (w, BODY), &axes(y.clone(), "dcl"), |ch| {
            capacity_line(ch, &x, &y)?;
            line(ch, &j.series, c, false)
        })
        .map_err(draw_error(&plot))?;
        panels.push(Panel {
            meta: meta(plot, &j.name, "1", [("discomfort", summary)]),
            width: w,
            height,
            svg,
        });
    }
    out.push(Section {
        id: "comfort",
        title: "Joint comfort",
        intro: format!(
            "{}: each joint's discomfort dcl (comfort level cl = 1 − dcl); above 1 the joint works beyond its capacity.",
            topic(topics::COMFORT)
        ),
        columns: 2,
        panels,
    });

    out.push(Section {
        id: "dcl_star",
        title: "Arm discomfort dcl*",
        intro: "dcl* = max over the joints of dcl; the background colour shows the joint that attains it (the limiting joint). Below: the frames carrying each flag.".into(),
        columns: 1,
        panels: vec![
            dcl_panel(data, &joints, colour, x.clone())?,
            flags_panel(data, x.clone())?,
        ],
    });

    if !data.landmarks.is_empty() {
        let w = column_width(3);
        let mut panels = Vec::new();
        for l in &data.landmarks {
            panels.push(landmark_panel(l, w, x.clone())?);
        }
        out.push(Section {
            id: "landmarks",
            title: "Predicted against measured landmarks",
            intro: format!(
                "{} (solid, gaps where the marker was missing) against {} (dashed), metres; R² = 1 − SS_res / SS_tot and MAE = mean |measured − predicted| over the frames with both.",
                topic(topics::MEASURED_LANDMARKS),
                topic(topics::LANDMARKS)
            ),
            columns: 3,
            panels,
        });
    }
    Ok(out)
}

fn meta<const N: usize>(
    plot: String,
    title: &str,
    unit: &'static str,
    series: [(&'static str, Summary); N],
) -> PanelMeta {
    PanelMeta {
        plot,
        title: title.to_string(),
        unit,
        primary: series.first().map_or("", |s| s.0),
        series: series.into_iter().collect(),
        fit: None,
        limiting_frames: BTreeMap::new(),
        flag_frames: BTreeMap::new(),
    }
}

/// A number with three significant digits but at least one decimal, without "-0".
fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v:.1}");
    }
    let magnitude = v.abs().log10().floor() as i32;
    fixed(v, (2 - magnitude).clamp(1, 6) as usize)
}

/// `v` with `decimals` decimals, "-0.0" written as "0.0".
fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

fn range_text(s: &Summary, unit: &str) -> String {
    match (s.min, s.max) {
        (Some(lo), Some(hi)) => format!("{} … {}{unit}", num(lo), num(hi)),
        _ => "no values".to_string(),
    }
}

/// Left axis area of the full-width panels, wide enough for the flag names so that the dcl*
/// panel and the flags strip below it share their time axis.
const WIDE_Y_AREA: u32 = 130;

fn dcl_panel(
    data: &ReportData,
    joints: &[String],
    colour: impl Fn(&str) -> RGBColor,
    x: Range<f64>,
) -> Result<Panel, ReportError> {
    let s = &data.dcl_star;
    let summary = Summary::of(s.values());
    let mut limiting_frames: BTreeMap<String, usize> = BTreeMap::new();
    for j in data.limiting.iter().flatten() {
        *limiting_frames.entry(j.clone()).or_default() += 1;
    }
    let peak =
        s.t.iter()
            .zip(&s.y)
            .zip(data.limiting.iter().chain(std::iter::repeat(&None)))
            .filter_map(|((t, y), j)| Some((*t, (*y)?, j.as_deref().unwrap_or("none"))))
            .max_by(|a, b| a.1.total_cmp(&b.1));
    let y = y_range(s.values(), &[0.0]);
    let mut legend = vec![(Swatch::Line(INK), "dcl*".to_string())];
    if y.contains(&1.0) {
        legend.push((Swatch::Dashed(INK), "capacity (dcl = 1)".to_string()));
    }
    // Legend in joint order; only joints that limit somewhere.
    for j in joints {
        if let Some(n) = limiting_frames.get(j) {
            legend.push((Swatch::Band(colour(j)), format!("{j} ({n} frames)")));
        }
    }
    let frame = Frame {
        title: "dcl* and the limiting joint".into(),
        stats: match peak {
            Some((t, y, j)) => format!("peak {} at {t:.2} s ({j})", num(y)),
            None => "no values".into(),
        },
        legend,
    };
    let w = column_width(1);
    let axes = Axes {
        x: x.clone(),
        y: y.clone(),
        y_desc: "dcl*".into(),
        y_labels: 6,
        y_area: WIDE_Y_AREA,
    };
    let (svg, height) = render(&frame, (w, 260), &axes, |ch| {
        shading(ch, s, &data.limiting, &colour, &y)?;
        capacity_line(ch, &x, &y)?;
        line(ch, s, INK, false)
    })
    .map_err(draw_error("dcl_star"))?;
    let mut meta = meta("dcl_star".into(), "dcl*", "1", [("dcl_star", summary)]);
    meta.limiting_frames = limiting_frames;
    Ok(Panel {
        meta,
        width: w,
        height,
        svg,
    })
}

/// One row per flag that occurs, marking the frames that carry it.
fn flags_panel(data: &ReportData, x: Range<f64>) -> Result<Panel, ReportError> {
    let rows: Vec<&FlagCount> = data.flags.iter().filter(|f| f.frames > 0).collect();
    let n = rows.len().max(1);
    let t = &data.dcl_star.t;
    let step = typical_step(t);
    let frame = Frame {
        title: "Flagged frames".into(),
        stats: if rows.is_empty() {
            "no frame is flagged".into()
        } else {
            format!(
                "{} of {} frames flagged",
                data.frame_flags.iter().filter(|f| **f != 0).count(),
                data.frame_flags.len()
            )
        },
        legend: Vec::new(),
    };
    let axes = Axes {
        x,
        y: 0.0..n as f64,
        y_desc: String::new(),
        y_labels: 0,
        y_area: WIDE_Y_AREA,
    };
    let label = font(12.0)
        .color(&INK)
        .pos(Pos::new(HPos::Right, VPos::Center));
    let (svg, height) = render(&frame, (column_width(1), 50 + 24 * n as u32), &axes, |ch| {
        for (r, f) in rows.iter().enumerate() {
            // First flag on top.
            let lo = (n - 1 - r) as f64;
            let at = (ch.x_range().start, lo + 0.5);
            let name = format!("{} ({})", f.name, f.frames);
            ch.draw_series(std::iter::once(
                EmptyElement::at(at) + Text::new(name, (-8, 0), label.clone()),
            ))
            .drawn()?;
            let mut i = 0;
            while i < t.len() {
                if data.frame_flags.get(i).is_some_and(|b| b & f.bit != 0) {
                    let mut k = i + 1;
                    while k < t.len() && data.frame_flags.get(k).is_some_and(|b| b & f.bit != 0) {
                        k += 1;
                    }
                    let end = t.get(k).copied().unwrap_or(t[k - 1] + step);
                    ch.draw_series(std::iter::once(Rectangle::new(
                        [(t[i], lo + 0.2), (end, lo + 0.8)],
                        INK.mix(0.75).filled(),
                    )))
                    .drawn()?;
                    i = k;
                } else {
                    i += 1;
                }
            }
        }
        Ok(())
    })
    .map_err(draw_error("flags"))?;
    let mut meta = meta::<0>("flags".into(), "flagged frames", "frames", []);
    meta.flag_frames = rows.iter().map(|f| (f.name.clone(), f.frames)).collect();
    Ok(Panel {
        meta,
        width: column_width(1),
        height,
        svg,
    })
}

fn landmark_panel(l: &LandmarkAxis, w: u32, x: Range<f64>) -> Result<Panel, ReportError> {
    let plot = format!("landmark:{}:{}", l.landmark, l.axis);
    let measured = Series {
        t: l.t.clone(),
        y: l.measured.clone(),
    };
    let predicted = Series {
        t: l.t.clone(),
        y: l.predicted.clone(),
    };
    let m = Summary::of(measured.values());
    let p = Summary::of(predicted.values());
    let axis = l.axis.to_uppercase();
    let title = format!("{} {axis}", l.landmark);
    let frame = Frame {
        title: title.clone(),
        stats: fit_text(&l.fit),
        legend: vec![
            (Swatch::Line(MEASURED), "measured".into()),
            (Swatch::Dashed(PREDICTED), "predicted".into()),
        ],
    };
    let axes = Axes {
        x,
        y: y_range(measured.values().chain(predicted.values()), &[]),
        y_desc: format!("{axis} (m)"),
        y_labels: 6,
        y_area: 66,
    };
    let (svg, height) = render(&frame, (w, BODY), &axes, |ch| {
        line(ch, &measured, MEASURED, false)?;
        line(ch, &predicted, PREDICTED, true)
    })
    .map_err(draw_error(&plot))?;
    let mut meta = meta(plot, &title, "m", [("measured", m), ("predicted", p)]);
    meta.fit = Some(l.fit);
    Ok(Panel {
        meta,
        width: w,
        height,
        svg,
    })
}

fn fit_text(f: &Fit) -> String {
    let r2 = f.r2.map_or("n/a".to_string(), |r| format!("{r:.3}"));
    let mae = f
        .mae
        .map_or("n/a".to_string(), |e| format!("{:.1} mm", e * 1e3));
    format!("R² {r2}, MAE {mae} (n {})", f.n)
}

fn draw_error(plot: &str) -> impl FnOnce(String) -> ReportError + '_ {
    move |message| ReportError::Draw {
        plot: plot.to_string(),
        message,
    }
}

/// plotters' errors carry the backend's error type; the report only needs their message.
trait Drawn<T> {
    fn drawn(self) -> Result<T, String>;
}

impl<T, E: std::fmt::Display> Drawn<T> for Result<T, E> {
    fn drawn(self) -> Result<T, String> {
        self.map_err(|e| e.to_string())
    }
}

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

enum Swatch {
    Line(RGBColor),
    Dashed(RGBColor),
    Band(RGBColor),
}

/// A panel's header: a bold title, summary text on the right, legend lines below.
struct Frame {
    title: String,
    stats: String,
    legend: Vec<(Swatch, String)>,
}

/// A panel's axes: time in s on x, `y_desc` on y.
struct Axes {
    x: Range<f64>,
    y: Range<f64>,
    y_desc: String,
    /// Tick labels on y (0: none).
    y_labels: usize,
    /// Width of the area left of the plot for the y labels, px.
    y_area: u32,
}

/// Height of the plot below a panel's header, px.
const BODY: u32 = 232;
const TITLE_HEIGHT: i32 = 28;
const LEGEND_ROW: i32 = 18;

fn font(px: f64) -> FontDesc<'static> {
    // plotters writes font-size = size / 1.24 into the SVG.
    (FONT, px * 1.24).into_font()
}

fn text_style(px: f64, h: HPos) -> TextStyle<'static> {
    font(px).color(&INK).pos(Pos::new(h, VPos::Top))
}

/// A rough width of `s` at `px` (the browser lays out the real text; this only spaces the
/// legend entries).
fn text_width(s: &str, px: f64) -> i32 {
    (s.chars().count() as f64 * px * 0.55).ceil() as i32
}

/// Where each legend entry goes: (x, y) of its swatch, wrapping to a new row at `width`.
fn legend_layout(f: &Frame, width: u32) -> Vec<(i32, i32)> {
    let (mut x, mut y) = (12, TITLE_HEIGHT);
    let mut out = Vec::new();
    for (_, label) in &f.legend {
        let w = 28 + text_width(label, 12.0);
        if x > 12 && x + w > width as i32 - 12 {
            x = 12;
            y += LEGEND_ROW;
        }
        out.push((x, y));
        x += w + 18;
    }
    out
}

fn header_height(f: &Frame, width: u32) -> u32 {
    match legend_layout(f, width).last() {
        Some(&(_, y)) => (y + LEGEND_ROW + 2) as u32,
        None => TITLE_HEIGHT as u32,
    }
}

fn draw_header(area: &DrawingArea<SVGBackend<'_>, Shift>, f: &Frame) -> Result<(), String> {
    let (w, _) = area.dim_in_pixel();
    let bold = font(15.0)
        .style(FontStyle::Bold)
        .color(&INK)
        .pos(Pos::new(HPos::Left, VPos::Top));
    area.draw(&Text::new(f.title.clone(), (12, 6), bold))
        .drawn()?;
    area.draw(&Text::new(
        f.stats.clone(),
        (w as i32 - 14, 7),
        text_style(13.0, HPos::Right),
    ))
    .drawn()?;
    for ((swatch, label), (x, y)) in f.legend.iter().zip(legend_layout(f, w)) {
        match swatch {
            Swatch::Line(c) => {
                area.draw(&PathElement::new(
                    vec![(x, y + 7), (x + 22, y + 7)],
                    c.stroke_width(2),
                ))
                .drawn()?;
            }
            Swatch::Dashed(c) => {
                for k in 0..3 {
                    let a = x + k * 9;
                    area.draw(&PathElement::new(
                        vec![(a, y + 7), (a + 5, y + 7)],
                        c.stroke_width(2),
                    ))
                    .drawn()?;
                }
            }
            Swatch::Band(c) => {
                area.draw(&Rectangle::new(
                    [(x, y + 1), (x + 22, y + 13)],
                    c.mix(0.3).filled(),
                ))
                .drawn()?;
            }
        }
        area.draw(&Text::new(
            label.clone(),
            (x + 28, y),
            text_style(12.0, HPos::Left),
        ))
        .drawn()?;
    }
    Ok(())
}

/// Draws one panel into an SVG string: header, axes, then `draw`. `size` is the width and the
/// height below the header; returns the SVG and its full height.
fn render(
    frame: &Frame,
    (width, body): (u32, u32),
    axes: &Axes,
    draw: impl FnOnce(&mut Chart<'_, '_>) -> Result<(), String>,
) -> Result<(String, u32), String> {
    let head_height = header_height(frame, width);
    let height = head_height + body;
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).drawn()?;
        let (head, plot) = root.split_vertically(head_height);
        draw_header(&head, frame)?;
        let mut chart = ChartBuilder::on(&plot)
            .margin_left(6)
            .margin_right(16)
            .margin_top(4)
            .margin_bottom(6)
            .x_label_area_size(38)
            .y_label_area_size(axes.y_area)
            .build_cartesian_2d(axes.x.clone(), axes.y.clone())
            .drawn()?;
        // As many decimals as the tick spacing needs, so ticks read 80 or 0.05, never -0.0.
        let decimals = tick_decimals(&axes.y, axes.y_labels);
        let y_tick = move |v: &f64| fixed(*v, decimals);
        let mut mesh = chart.configure_mesh();
        mesh.x_desc("time (s)")
            .label_style(font(12.0).color(&INK))
            .axis_desc_style(font(13.0).color(&INK))
            .bold_line_style(RGBColor(222, 222, 222))
            .light_line_style(RGBColor(242, 242, 242))
            .max_light_lines(2)
            .axis_style(RGBColor(120, 120, 120))
            .x_labels(12)
            .y_labels(axes.y_labels)
            .y_label_formatter(&y_tick);
        if axes.y_labels == 0 {
            mesh.disable_y_mesh();
        }
        if !axes.y_desc.is_empty() {
            mesh.y_desc(axes.y_desc.as_str());
        }
        mesh.draw().drawn()?;
        draw(&mut chart)?;
        root.present().drawn()?;
    }
    Ok((buf, height))
}

/// Decimals for the tick labels plotters puts on `range` with at most `labels` ticks: enough
/// to tell its tick spacing apart (asked of plotters' own key points, which may be more or
/// closer than `labels` suggests).
fn tick_decimals(range: &Range<f64>, labels: usize) -> usize {
    let ticks = RangedCoordf64::from(range.clone()).key_points(labels);
    let Some(step) = ticks.windows(2).map(|w| w[1] - w[0]).reduce(f64::min) else {
        return 1;
    };
    (0..9)
        .find(|&d| {
            let x = step * 10f64.powi(d as i32);
            (x - x.round()).abs() < 1e-6 * x.max(1.0)
        })
        .unwrap_or(9)
}

/// The y range of `values` and `include`, padded; a flat or empty series still gets a range.
fn y_range(values: impl Iterator<Item = f64>, include: &[f64]) -> Range<f64> {
    let (lo, hi) = values
        .chain(include.iter().copied())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return 0.0..1.0;
    }
    let span = hi - lo;
    if span <= 1e-12 * hi.abs().max(1.0) {
        let pad = (hi.abs() * 0.05).max(0.5);
        return lo - pad..hi + pad;
    }
    lo - span * 0.06..hi + span * 0.06
}

/// Contiguous runs of present values.
fn runs(s: &Series) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur = Vec::new();
    for (t, y) in s.t.iter().zip(&s.y) {
        match y {
            Some(y) => cur.push((*t, *y)),
            None if !cur.is_empty() => out.push(std::mem::take(&mut cur)),
            None => {}
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// `run` reduced to its first, lowest, highest and last point per pixel column when it has
/// many more points than the plot has columns: the drawn line looks the same (spikes kept)
/// while a long recording does not make the report huge. The summaries use every value.
fn envelope(run: Vec<(f64, f64)>, x: &Range<f64>, columns: usize) -> Vec<(f64, f64)> {
    let span = x.end - x.start;
    if run.len() <= 4 * columns || span.is_nan() || span <= 0.0 || columns == 0 {
        return run;
    }
    let column = |t: f64| (((t - x.start) / span * columns as f64).floor() as i64).max(0);
    let mut out = Vec::with_capacity(4 * columns);
    let mut i = 0;
    while i < run.len() {
        let c = column(run[i].0);
        let mut k = i;
        while k < run.len() && column(run[k].0) == c {
            k += 1;
        }
        let bucket = &run[i..k];
        let lowest = (0..bucket.len()).min_by(|&a, &b| bucket[a].1.total_cmp(&bucket[b].1));
        let highest = (0..bucket.len()).max_by(|&a, &b| bucket[a].1.total_cmp(&bucket[b].1));
        let mut keep: Vec<usize> = [Some(0), lowest, highest, Some(bucket.len() - 1)]
            .into_iter()
            .flatten()
            .collect();
        keep.sort_unstable();
        keep.dedup();
        out.extend(keep.into_iter().map(|j| bucket[j]));
        i = k;
    }
    out
}

/// The runs of `s` as drawn on `ch` (see [`envelope`]).
fn plotted_runs(ch: &Chart<'_, '_>, s: &Series) -> Vec<Vec<(f64, f64)>> {
    let x = ch.x_range();
    let columns = ch.plotting_area().dim_in_pixel().0 as usize;
    runs(s)
        .into_iter()
        .map(|r| envelope(r, &x, columns))
        .collect()
}

/// A series as lines broken at missing values; a lone value between gaps is a dot.
fn line(ch: &mut Chart<'_, '_>, s: &Series, c: RGBColor, dashed: bool) -> Result<(), String> {
    if dashed {
        for run in plotted_runs(ch, s) {
            if run.len() == 1 {
                ch.draw_series(std::iter::once(Circle::new(run[0], 2, c.filled())))
                    .drawn()?;
            } else {
                ch.draw_series(DashedLineSeries::new(run, 6, 4, c.stroke_width(2)))
                    .drawn()?;
            }
        }
        return Ok(());
    }
    line_width(ch, s, c, 2)
}

fn line_width<C: Color>(
    ch: &mut Chart<'_, '_>,
    s: &Series,
    c: C,
    width: u32,
) -> Result<(), String> {
    for run in plotted_runs(ch, s) {
        if run.len() == 1 {
            ch.draw_series(std::iter::once(Circle::new(run[0], width, c.filled())))
                .drawn()?;
        } else {
            ch.draw_series(LineSeries::new(run, c.stroke_width(width)))
                .drawn()?;
        }
    }
    Ok(())
}

/// The band between -max and +max, faint, with its edges, clipped to the y range `y`
/// (plotters draws outside the plot area otherwise).
fn band(ch: &mut Chart<'_, '_>, max: &Series, c: RGBColor, y: &Range<f64>) -> Result<(), String> {
    let clip = |v: f64| v.clamp(y.start, y.end);
    for run in plotted_runs(ch, max) {
        let mut poly: Vec<(f64, f64)> = run.iter().map(|&(t, m)| (t, clip(m))).collect();
        poly.extend(run.iter().rev().map(|&(t, m)| (t, clip(-m))));
        ch.draw_series(std::iter::once(Polygon::new(poly, c.mix(0.12).filled())))
            .drawn()?;
        for sign in [1.0, -1.0] {
            let edge = Series {
                t: run.iter().map(|p| p.0).collect(),
                y: run
                    .iter()
                    .map(|&(_, m)| Some(sign * m).filter(|v| y.contains(v)))
                    .collect(),
            };
            line_width(ch, &edge, c.mix(0.5), 1)?;
        }
    }
    Ok(())
}

/// The dcl = 1 line, where it falls inside the y range.
fn capacity_line(ch: &mut Chart<'_, '_>, x: &Range<f64>, y: &Range<f64>) -> Result<(), String> {
    if y.contains(&1.0) {
        ch.draw_series(DashedLineSeries::new(
            [(x.start, 1.0), (x.end, 1.0)],
            8,
            5,
            INK.mix(0.7).stroke_width(1),
        ))
        .drawn()?;
    }
    Ok(())
}

/// The background of each frame in the colour of its limiting joint, from that frame's time
/// to the next one's (the last frame gets the typical frame spacing).
fn shading(
    ch: &mut Chart<'_, '_>,
    s: &Series,
    limiting: &[Option<String>],
    colour: &impl Fn(&str) -> RGBColor,
    y: &Range<f64>,
) -> Result<(), String> {
    let t = &s.t;
    let step = typical_step(t);
    let mut i = 0;
    while i < t.len() {
        let j0 = limiting.get(i).cloned().flatten();
        let mut k = i + 1;
        while k < t.len() && limiting.get(k).cloned().flatten() == j0 {
            k += 1;
        }
        if let Some(j) = j0 {
            let end = t.get(k).copied().unwrap_or(t[k - 1] + step);
            ch.draw_series(std::iter::once(Rectangle::new(
                [(t[i], y.start), (end, y.end)],
                colour(&j).mix(0.22).filled(),
            )))
            .drawn()?;
        }
        i = k;
    }
    Ok(())
}

/// The median spacing of `t` (0 for fewer than two times).
fn typical_step(t: &[f64]) -> f64 {
    let mut d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_break_at_missing_values() {
        let s = Series {
            t: vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
            y: vec![Some(1.0), Some(2.0), None, Some(3.0), None, None],
        };
        assert_eq!(
            runs(&s),
            vec![vec![(0.0, 1.0), (1.0, 2.0)], vec![(3.0, 3.0)]]
        );
    }

    #[test]
    fn envelope_keeps_each_columns_extremes_of_a_dense_run_and_leaves_sparse_ones() {
        let sparse: Vec<(f64, f64)> = (0..8).map(|i| (i as f64, i as f64)).collect();
        assert_eq!(envelope(sparse.clone(), &(0.0..8.0), 2), sparse);
        // 100 points over 2 columns, with a spike in each half.
        let dense: Vec<(f64, f64)> = (0..100)
            .map(|i| {
                let y = match i {
                    20 => 9.0,
                    70 => -9.0,
                    _ => 0.0,
                };
                (i as f64 / 100.0, y)
            })
            .collect();
        let e = envelope(dense, &(0.0..1.0), 2);
        assert!(e.len() <= 8, "{e:?}");
        assert!(e.contains(&(0.2, 9.0)) && e.contains(&(0.7, -9.0)));
        assert_eq!(e.first(), Some(&(0.0, 0.0)));
        assert_eq!(e.last(), Some(&(0.99, 0.0)));
        assert!(e.windows(2).all(|w| w[0].0 <= w[1].0), "time order");
    }

    #[test]
    fn y_range_pads_and_survives_flat_or_empty_series() {
        let r = y_range([0.0, 10.0].into_iter(), &[]);
        assert!(r.start < 0.0 && r.end > 10.0);
        let r = y_range([2.0, 2.0].into_iter(), &[]);
        assert!(r.start < 2.0 && r.end > 2.0);
        assert_eq!(y_range(std::iter::empty(), &[]), 0.0..1.0);
        let r = y_range([3.0].into_iter(), &[0.0]);
        assert!(r.start < 0.0 && r.end > 3.0);
    }

    #[test]
    fn numbers_have_three_significant_digits_and_no_negative_zero() {
        assert_eq!(num(87.34), "87.3");
        assert_eq!(num(136.12), "136.1");
        assert_eq!(num(0.01234), "0.0123");
        assert_eq!(num(-0.00001), "-0.000010");
        assert_eq!(num(0.0), "0.0");
        assert_eq!(fixed(-0.0001, 2), "0.00");
        assert_eq!(fixed(-1.5, 0), "-2");
    }

    #[test]
    fn tick_decimals_follow_the_tick_spacing() {
        assert_eq!(tick_decimals(&(-13.0..90.0), 6), 0); // steps of 20
        assert_eq!(tick_decimals(&(0.25..0.7), 6), 1); // 0.1
        assert_eq!(tick_decimals(&(0.0..0.0035), 6), 3); // 0.001
        assert_eq!(tick_decimals(&(0.0..0.18), 6), 2); // 0.05
        assert_eq!(tick_decimals(&(0.0..0.6), 6), 1); // 0.1
        // plotters steps by 0.5 here although 6 labels of 1 would do.
        assert_eq!(tick_decimals(&(-1.77..1.32), 6), 1);
    }

    #[test]
    fn typical_step_is_the_median_spacing() {
        assert!((typical_step(&[0.0, 0.01, 0.02, 0.5]) - 0.01).abs() < 1e-12);
        assert_eq!(typical_step(&[1.0]), 0.0);
    }
}
