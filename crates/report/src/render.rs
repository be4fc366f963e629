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

/// Renders the report of `data`.
pub fn render(data: &ReportData, format: Format) -> Result<Rendered, ReportError> {
    let sections = sections(data)?;
    let text = match format {
        Format::Html => html(data, &sections),
        Format::Svg => svg(data, &sections),
    };
    Ok(Rendered {
        text,
        panels: sections.iter().map(|s| s.panels.len()).sum(),
    })
}

/// A rendered report.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// The HTML page or the SVG document.
    pub text: String,
    /// Number of plots in it.
    pub panels: usize,
}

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
        panels: sections
            .iter()
            .flat_map(|s| s.panels.iter().map(|p| &p.meta))
            .collect(),
    };
    // Serializing plain structs of numbers and strings cannot fail; keep the report usable
    // (without its data block) should it ever.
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

/// `data-*` attributes of a panel: its id, unit, the summary of its primary series and, for
/// landmarks, the fit. Numbers are written in Rust's shortest round-trip form.
fn data_attrs(m: &PanelMeta) -> String {
    let mut a = format!(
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
        ("Input".to_string(), data.file.clone()),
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

fn html(data: &ReportData, sections: &[Section]) -> String {
    let name = esc(&data.file);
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
         </style>\n</head>\n<body>\n<main>\n<header>\n<h1>armcomfort report: {name}</h1>\n\
         <table class=\"facts\">\n",
        gen = esc(&generator()),
    );
    for (k, v) in facts(data) {
        let _ = writeln!(h, "<tr><th>{}</th><td>{}</td></tr>", esc(&k), esc(&v));
    }
    h.push_str("</table>\n</header>\n");
    for s in sections {
        let col = (CONTENT_WIDTH - GAP * (s.columns - 1)) / s.columns;
        let _ = write!(
            h,
            "<section id=\"{}\">\n<h2>{}</h2>\n<p class=\"intro\">{}</p>\n\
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
                data_attrs(&p.meta),
                esc(&p.meta.title),
                p.svg
            );
        }
        h.push_str("</div>\n</section>\n");
    }
    let _ = write!(
        h,
        "<script type=\"application/json\" id=\"{DATA_ID}\">{}</script>\n</main>\n</body>\n</html>\n",
        json(data, sections)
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

fn svg(data: &ReportData, sections: &[Section]) -> String {
    let width = CONTENT_WIDTH + 2 * MARGIN;
    let mut body = String::new();
    let mut y = MARGIN + 24;
    let _ = writeln!(
        body,
        "<g id=\"header\" fill=\"#222\">\n<text x=\"{MARGIN}\" y=\"{y}\" font-size=\"22\" font-weight=\"bold\">armcomfort report: {}</text>",
        esc(&data.file)
    );
    y += 10;
    for (k, v) in facts(data) {
        y += 20;
        let _ = writeln!(
            body,
            "<text x=\"{MARGIN}\" y=\"{y}\" font-size=\"14\"><tspan font-weight=\"bold\">{}</tspan>  {}</text>",
            esc(&k),
            esc(&v)
        );
    }
    body.push_str("</g>\n");
    for s in sections {
        y += 44;
        let _ = writeln!(
            body,
            "<g id=\"{}\">\n<text x=\"{MARGIN}\" y=\"{y}\" font-size=\"18\" font-weight=\"bold\" fill=\"#222\">{}</text>",
            s.id,
            esc(s.title)
        );
        // SVG text does not wrap; break the intro at about the content width.
        for part in wrap(&s.intro, 160) {
            y += 20;
            let _ = writeln!(
                body,
                "<text x=\"{MARGIN}\" y=\"{y}\" font-size=\"14\" fill=\"#444\">{}</text>",
                esc(&part)
            );
        }
        y += 12;
        let mut row_height = 0;
        for (i, p) in s.panels.iter().enumerate() {
            let c = i as u32 % s.columns;
            if c == 0 && i > 0 {
                y += row_height + GAP;
                row_height = 0;
            }
            row_height = row_height.max(p.height);
            let x = MARGIN + c * (p.width + GAP);
            let _ = write!(
                body,
                "<g {} transform=\"translate({x},{y})\">\n<title>{}</title>\n{}</g>\n",
                data_attrs(&p.meta),
                esc(&p.meta.title),
                p.svg
            );
        }
        y += row_height;
        body.push_str("</g>\n");
    }
    let height = y + MARGIN;
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" \
         viewBox=\"0 0 {width} {height}\" font-family=\"sans-serif\">\n\
         <title>armcomfort report: {}</title>\n\
         <desc>{}</desc>\n\
         <script type=\"application/json\" id=\"{DATA_ID}\">{}</script>\n\
         <rect width=\"100%\" height=\"100%\" fill=\"#f6f6f6\"/>\n{body}</svg>\n",
        esc(&data.file),
        esc(&generator()),
        json(data, sections)
    )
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
