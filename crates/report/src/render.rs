//! Assembling the panels into one self-contained HTML page or one SVG.

use std::fmt::Write as _;

use serde::Serialize;

use crate::ReportError;
use crate::data::{FlagCount, ReportData};
use crate::plot::{CONTENT_WIDTH, GAP, PanelMeta, Section, sections};

/// The report's file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// One HTML file with the header and every panel's SVG inline (no scripts, no network).
    Html,
    /// One SVG with the header and every panel stacked.
    Svg,
}

/// The `id` of the JSON block holding the per-panel summaries.
pub const DATA_ID: &str = "armcomfort-report-data";
const MARGIN: u32 = 20;

/// Renders the report of `data`: a one-arm file's report, or one arm of a two-arm file's
/// (then on the page layout of [`render_arms`]).
pub fn render(data: &ReportData, format: Format) -> Result<Rendered, ReportError> {
    render_arms(std::slice::from_ref(data), format)
}

/// Renders the report of `arms`, the arms of one file as [`crate::decode_arms`] gives them.
/// A one-arm file's (one entry with `arm` `None`) is the classic page; arms of a two-arm file
/// get one page with a heading per arm ("Right arm", "Left arm") over that arm's facts and
/// sections, each panel marked `data-arm="<side>"` and the JSON keyed by arm (see the crate
/// documentation).
pub fn render_arms(arms: &[ReportData], format: Format) -> Result<Rendered, ReportError> {
    let drawn = arms
        .iter()
        .map(|d| Ok((d, sections(d)?)))
        .collect::<Result<Vec<_>, ReportError>>()?;
    let panels = drawn
        .iter()
        .flat_map(|(_, s)| s.iter())
        .map(|s| s.panels.len())
        .sum();
    let text = match drawn.as_slice() {
        [] => return Err(ReportError::Output("no arm to report".to_string())),
        [(d, s)] if d.arm.is_none() => match format {
            Format::Html => html(d, s),
            Format::Svg => svg(d, s),
        },
        _ => match format {
            Format::Html => html_arms(&drawn),
            Format::Svg => svg_arms(&drawn),
        },
    };
    Ok(Rendered { text, panels })
}

/// A rendered report.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// The HTML page or the SVG document.
    pub text: String,
    /// Number of plots in it.
    pub panels: usize,
}

/// One arm and its drawn sections.
type Drawn<'a> = (&'a ReportData, Vec<Section>);

/// Machine-readable contents of the report (embedded as JSON).
#[derive(Serialize)]
struct Doc<'a> {
    generator: String,
    file: &'a str,
    frames: usize,
    duration_s: f64,
    rate_hz: Option<f64>,
    joints: Vec<String>,
    flags: &'a [FlagCount],
    notes: &'a [String],
    panels: Vec<&'a PanelMeta>,
}

/// A two-arm report's JSON: `sides` in page order and `arms` by side.
#[derive(Serialize)]
struct ArmsDoc<'a> {
    generator: String,
    file: &'a str,
    sides: Vec<&'a str>,
    arms: ArmMap<'a>,
}

/// One arm's part of [`ArmsDoc`]: [`Doc`]'s per-arm fields.
#[derive(Serialize)]
struct ArmDoc<'a> {
    side: &'a str,
    frames: usize,
    duration_s: f64,
    rate_hz: Option<f64>,
    joints: Vec<String>,
    flags: &'a [FlagCount],
    notes: &'a [String],
    panels: Vec<&'a PanelMeta>,
}

/// The arms as a JSON object in page order.
struct ArmMap<'a>(Vec<ArmDoc<'a>>);

impl Serialize for ArmMap<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().map(|a| (a.side, a)))
    }
}

fn metas(sections: &[Section]) -> Vec<&PanelMeta> {
    sections
        .iter()
        .flat_map(|s| s.panels.iter().map(|p| &p.meta))
        .collect()
}

fn json(data: &ReportData, sections: &[Section]) -> String {
    let doc = Doc {
        generator: generator(),
        file: &data.file,
        frames: data.frames,
        duration_s: data.duration_s,
        rate_hz: data.rate_hz,
        joints: data.joint_names(),
        flags: &data.flags,
        notes: &data.notes,
        panels: metas(sections),
    };
    // Serializing plain structs of numbers and strings cannot fail; keep the report usable
    // (without its data block) should it ever.
    embeddable(&serde_json::to_string(&doc).unwrap_or_else(|_| "null".to_string()))
}

fn json_arms(arms: &[Drawn<'_>]) -> String {
    let docs: Vec<ArmDoc<'_>> = arms
        .iter()
        .map(|(d, s)| ArmDoc {
            side: side_of(d),
            frames: d.frames,
            duration_s: d.duration_s,
            rate_hz: d.rate_hz,
            joints: d.joint_names(),
            flags: &d.flags,
            notes: &d.notes,
            panels: metas(s),
        })
        .collect();
    let doc = ArmsDoc {
        generator: generator(),
        file: file_of(arms),
        sides: docs.iter().map(|a| a.side).collect(),
        arms: ArmMap(docs),
    };
    embeddable(&serde_json::to_string(&doc).unwrap_or_else(|_| "null".to_string()))
}

/// JSON text safe inside a `<script>` element of HTML and of XML: '<', '>' and '&' only occur
/// inside JSON strings, where \u escapes mean the same, so `</script>` and entities cannot.
fn embeddable(json: &str) -> String {
    json.replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026")
}

fn generator() -> String {
    format!("armcomfort-report {}", env!("CARGO_PKG_VERSION"))
}

/// An arm's side as the page names it (`arm` where a two-arm page has an arm without one).
fn side_of(d: &ReportData) -> &str {
    d.arm.as_deref().unwrap_or("arm")
}

fn file_of<'a>(arms: &[Drawn<'a>]) -> &'a str {
    arms.first().map_or("", |(d, _)| d.file.as_str())
}

/// "Right arm" for `right`.
fn arm_title(side: &str) -> String {
    let mut c = side.chars();
    match c.next() {
        Some(f) if side != "arm" => format!("{}{} arm", f.to_uppercase(), c.as_str()),
        _ => "Arm".to_string(),
    }
}

/// Escapes text for HTML and XML content and attribute values.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// `data-*` attributes of a panel: its arm (on a two-arm page), id, unit, the summary of its
/// primary series and, for landmarks, the fit. Numbers are written in Rust's shortest
/// round-trip form.
fn data_attrs(m: &PanelMeta, arm: Option<&str>) -> String {
    let mut a = String::new();
    if let Some(side) = arm {
        let _ = write!(a, "data-arm=\"{}\" ", esc(side));
    }
    let _ = write!(
        a,
        "data-plot=\"{}\" data-unit=\"{}\"",
        esc(&m.plot),
        esc(m.unit)
    );
    if let Some(s) = m.series.get(m.primary) {
        let _ = write!(a, " data-n=\"{}\"", s.n);
        for (k, v) in [("min", s.min), ("max", s.max), ("mean", s.mean)] {
            if let Some(v) = v {
                let _ = write!(a, " data-{k}=\"{v}\"");
            }
        }
    }
    if let Some(f) = &m.fit {
        let _ = write!(a, " data-fit-n=\"{}\"", f.n);
        if let Some(r2) = f.r2 {
            let _ = write!(a, " data-r2=\"{r2}\"");
        }
        if let Some(mae) = f.mae {
            let _ = write!(a, " data-mae=\"{mae}\"");
        }
    }
    a
}

/// The header's facts as (label, value) lines.
fn facts(data: &ReportData) -> Vec<(String, String)> {
    let mut out = vec![("Input".to_string(), data.file.clone())];
    out.extend(arm_facts(data));
    out
}

/// The facts of one arm's frames.
fn arm_facts(data: &ReportData) -> Vec<(String, String)> {
    let rate = data
        .rate_hz
        .map_or("n/a".to_string(), |r| format!("{r:.1} Hz"));
    let comfort_frames = data.dcl_star.t.len();
    let flagged: Vec<String> = data
        .flags
        .iter()
        .map(|f| format!("{} (bit {}): {}", f.name, f.bit, f.frames))
        .collect();
    let mut out = vec![
        ("Duration".to_string(), format!("{:.3} s", data.duration_s)),
        ("Frames".to_string(), data.frames.to_string()),
        ("Rate".to_string(), rate),
        ("Joints".to_string(), data.joint_names().join(", ")),
        (
            format!("Flagged frames (of {comfort_frames})"),
            flagged.join("; "),
        ),
    ];
    for n in &data.notes {
        out.push(("Note".to_string(), n.clone()));
    }
    out
}

/// The page up to the header; `extra_css` is added to the style sheet.
fn html_head(file: &str, extra_css: &str) -> String {
    let name = esc(file);
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"generator\" content=\"{gen}\">\n<title>armcomfort report: {name}</title>\n\
         <style>\n\
         body{{font-family:sans-serif;margin:0;padding:20px;color:#222;background:#f6f6f6}}\n\
         main{{width:{CONTENT_WIDTH}px;margin:0 auto}}\n\
         h1{{font-size:22px;margin:0 0 10px}}\n\
         h2{{font-size:18px;margin:28px 0 4px}}\n\
         p.intro{{margin:0 0 10px;color:#444;font-size:14px}}\n\
         table.facts{{border-collapse:collapse;font-size:14px}}\n\
         table.facts th{{text-align:left;padding:2px 14px 2px 0;vertical-align:top;white-space:nowrap}}\n\
         table.facts td{{padding:2px 0}}\n\
         .grid{{display:grid;gap:{GAP}px}}\n\
         figure{{margin:0;background:#fff;outline:1px solid #ddd}}\n\
         figure svg{{display:block}}\n\
         {extra_css}</style>\n</head>\n<body>\n<main>\n<header>\n<h1>armcomfort report: {name}</h1>\n\
         <table class=\"facts\">\n",
        gen = esc(&generator()),
    );
    h
}

fn html_facts(h: &mut String, facts: &[(String, String)]) {
    for (k, v) in facts {
        let _ = writeln!(h, "<tr><th>{}</th><td>{}</td></tr>", esc(k), esc(v));
    }
}

/// The sections of one arm: ids prefixed by `prefix`, titles in `<{tag}>`, panels marked with
/// `arm`.
fn html_sections(h: &mut String, sections: &[Section], prefix: &str, tag: &str, arm: Option<&str>) {
    for s in sections {
        let col = (CONTENT_WIDTH - GAP * (s.columns - 1)) / s.columns;
        let _ = write!(
            h,
            "<section id=\"{prefix}{}\">\n<{tag}>{}</{tag}>\n<p class=\"intro\">{}</p>\n\
             <div class=\"grid\" style=\"grid-template-columns:repeat({}, {col}px)\">\n",
            s.id,
            esc(s.title),
            esc(&s.intro),
            s.columns
        );
        for p in &s.panels {
            let _ = write!(
                h,
                "<figure {} title=\"{}\">\n{}</figure>\n",
                data_attrs(&p.meta, arm),
                esc(&p.meta.title),
                p.svg
            );
        }
        h.push_str("</div>\n</section>\n");
    }
}

fn html(data: &ReportData, sections: &[Section]) -> String {
    let mut h = html_head(&data.file, "");
    html_facts(&mut h, &facts(data));
    h.push_str("</table>\n</header>\n");
    html_sections(&mut h, sections, "", "h2", None);
    let _ = write!(
        h,
        "<script type=\"application/json\" id=\"{DATA_ID}\">{}</script>\n</main>\n</body>\n</html>\n",
        json(data, sections)
    );
    h
}

/// A two-arm page: the file's header, then per arm a `<section class="arm" id="arm-<side>"
/// data-arm="<side>">` with its heading, its facts and its sections (ids `<side>-angles`, ...).
fn html_arms(arms: &[Drawn<'_>]) -> String {
    let mut h = html_head(
        file_of(arms),
        "h2.arm{font-size:21px;margin:34px 0 8px;padding:6px 12px;background:#e3e8ef;\
         border-left:6px solid #4a6a94}\n\
         h3{font-size:18px;margin:26px 0 4px}\n\
         table.facts a{color:#2a5d9f}\n",
    );
    html_facts(&mut h, &[("Input".to_string(), file_of(arms).to_string())]);
    let links: Vec<String> = arms
        .iter()
        .map(|(d, _)| {
            let side = esc(side_of(d));
            format!(
                "<a href=\"#arm-{side}\">{}</a>",
                esc(&arm_title(side_of(d)))
            )
        })
        .collect();
    let _ = writeln!(h, "<tr><th>Arms</th><td>{}</td></tr>", links.join(", "));
    h.push_str("</table>\n</header>\n");
    for (d, sections) in arms {
        let side = side_of(d);
        let _ = write!(
            h,
            "<section class=\"arm\" id=\"arm-{s}\" data-arm=\"{s}\">\n<h2 class=\"arm\">{}</h2>\n\
             <table class=\"facts\">\n",
            esc(&arm_title(side)),
            s = esc(side),
        );
        html_facts(&mut h, &arm_facts(d));
        h.push_str("</table>\n");
        html_sections(
            &mut h,
            sections,
            &format!("{}-", esc(side)),
            "h3",
            Some(side),
        );
        h.push_str("</section>\n");
    }
    let _ = write!(
        h,
        "<script type=\"application/json\" id=\"{DATA_ID}\">{}</script>\n</main>\n</body>\n</html>\n",
        json_arms(arms)
    );
    h
}

/// `text` in lines of at most about `width` characters, broken at spaces.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut cur = String::new();
    for word in text.split(' ') {
        if !cur.is_empty() && cur.chars().count() + 1 + word.chars().count() > width {
            lines.push(std::mem::take(&mut cur));
        }
        if !cur.is_empty() {
            cur.push(' ');
        }
        cur.push_str(word);
    }
    if !cur.is_empty() {
        lines.push(cur);
    }
    lines
}

/// Fact lines of the SVG, each 20 px below the last.
fn svg_facts(body: &mut String, y: &mut u32, facts: &[(String, String)]) {
    for (k, v) in facts {
        *y += 20;
        let _ = writeln!(
            body,
            "<text x=\"{MARGIN}\" y=\"{y}\" font-size=\"14\"><tspan font-weight=\"bold\">{}</tspan>  {}</text>",
            esc(k),
            esc(v)
        );
    }
}

/// The SVG's sections from `y` on, as [`html_sections`] lays out the page's.
fn svg_sections(
    body: &mut String,
    y: &mut u32,
    sections: &[Section],
    prefix: &str,
    arm: Option<&str>,
) {
    for s in sections {
        *y += 44;
        let _ = writeln!(
            body,
            "<g id=\"{prefix}{}\">\n<text x=\"{MARGIN}\" y=\"{y}\" font-size=\"18\" font-weight=\"bold\" fill=\"#222\">{}</text>",
            s.id,
            esc(s.title)
        );
        // SVG text does not wrap; break the intro at about the content width.
        for part in wrap(&s.intro, 160) {
            *y += 20;
            let _ = writeln!(
                body,
                "<text x=\"{MARGIN}\" y=\"{y}\" font-size=\"14\" fill=\"#444\">{}</text>",
                esc(&part)
            );
        }
        *y += 12;
        let mut row_height = 0;
        for (i, p) in s.panels.iter().enumerate() {
            let c = i as u32 % s.columns;
            if c == 0 && i > 0 {
                *y += row_height + GAP;
                row_height = 0;
            }
            row_height = row_height.max(p.height);
            let x = MARGIN + c * (p.width + GAP);
            let _ = write!(
                body,
                "<g {} transform=\"translate({x},{y})\">\n<title>{}</title>\n{}</g>\n",
                data_attrs(&p.meta, arm),
                esc(&p.meta.title),
                p.svg
            );
        }
        *y += row_height;
        body.push_str("</g>\n");
    }
}

fn svg_document(file: &str, body: &str, y: u32, json: &str) -> String {
    let width = CONTENT_WIDTH + 2 * MARGIN;
    let height = y + MARGIN;
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" \
         viewBox=\"0 0 {width} {height}\" font-family=\"sans-serif\">\n\
         <title>armcomfort report: {}</title>\n\
         <desc>{}</desc>\n\
         <script type=\"application/json\" id=\"{DATA_ID}\">{json}</script>\n\
         <rect width=\"100%\" height=\"100%\" fill=\"#f6f6f6\"/>\n{body}</svg>\n",
        esc(file),
        esc(&generator()),
    )
}

/// The header's title line; `y` is left on its baseline.
fn svg_title(body: &mut String, y: &mut u32, file: &str) {
    *y = MARGIN + 24;
    let _ = writeln!(
        body,
        "<g id=\"header\" fill=\"#222\">\n<text x=\"{MARGIN}\" y=\"{y}\" font-size=\"22\" font-weight=\"bold\">armcomfort report: {}</text>",
        esc(file)
    );
    *y += 10;
}

fn svg(data: &ReportData, sections: &[Section]) -> String {
    let mut body = String::new();
    let mut y = 0;
    svg_title(&mut body, &mut y, &data.file);
    svg_facts(&mut body, &mut y, &facts(data));
    body.push_str("</g>\n");
    svg_sections(&mut body, &mut y, sections, "", None);
    svg_document(&data.file, &body, y, &json(data, sections))
}

/// A two-arm SVG: the file's header, then per arm a `<g id="arm-<side>" data-arm="<side>">`
/// with its heading, its facts and its sections, as on the HTML page.
fn svg_arms(arms: &[Drawn<'_>]) -> String {
    let file = file_of(arms);
    let mut body = String::new();
    let mut y = 0;
    svg_title(&mut body, &mut y, file);
    let sides: Vec<&str> = arms.iter().map(|(d, _)| side_of(d)).collect();
    svg_facts(
        &mut body,
        &mut y,
        &[
            ("Input".to_string(), file.to_string()),
            ("Arms".to_string(), sides.join(", ")),
        ],
    );
    body.push_str("</g>\n");
    let content = CONTENT_WIDTH;
    for (d, sections) in arms {
        let side = side_of(d);
        y += 56;
        let _ = writeln!(
            body,
            "<g id=\"arm-{s}\" data-arm=\"{s}\">\n\
             <rect x=\"{MARGIN}\" y=\"{top}\" width=\"{content}\" height=\"34\" fill=\"#e3e8ef\"/>\n\
             <rect x=\"{MARGIN}\" y=\"{top}\" width=\"6\" height=\"34\" fill=\"#4a6a94\"/>\n\
             <text x=\"{tx}\" y=\"{y}\" font-size=\"21\" font-weight=\"bold\" fill=\"#222\">{}</text>",
            esc(&arm_title(side)),
            s = esc(side),
            top = y - 24,
            tx = MARGIN + 18,
        );
        y += 10;
        let _ = writeln!(body, "<g fill=\"#222\">");
        svg_facts(&mut body, &mut y, &arm_facts(d));
        body.push_str("</g>\n");
        svg_sections(
            &mut body,
            &mut y,
            sections,
            &format!("{}-", esc(side)),
            Some(side),
        );
        body.push_str("</g>\n");
    }
    svg_document(file, &body, y, &json_arms(arms))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_breaks_at_spaces_within_the_width() {
        assert_eq!(wrap("aa bb cc dd", 5), ["aa bb", "cc dd"]);
        assert_eq!(wrap("averylongword x", 4), ["averylongword", "x"]);
        assert!(wrap("", 10).is_empty());
    }

    #[test]
    fn json_block_cannot_close_its_script_element_and_reads_back_the_same() {
        let text = serde_json::to_string(&["</script><b>&amp;"]).unwrap();
        let safe = embeddable(&text);
        assert!(!safe.contains('<') && !safe.contains('&'));
        let back: Vec<String> = serde_json::from_str(&safe).unwrap();
        assert_eq!(back, ["</script><b>&amp;"]);
    }

    #[test]
    fn text_is_escaped_for_html_and_xml() {
        assert_eq!(esc("a<b>&\"'"), "a&lt;b&gt;&amp;&quot;&#39;");
    }
}
