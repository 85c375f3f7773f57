//! The demo's report: `DIR/report/index.html` (self-contained: inline CSS, pictures as
//! base64 data URIs, no script, no external link) and `DIR/report/report.md` (the same
//! content, pictures copied into `DIR/report/img/`).
//!
//! The report is built from whatever the demo folder holds, one section per stage folder:
//!
//! | folder        | section                                           |
//! |---------------|---------------------------------------------------|
//! | `dataset/`    | the dataset table (paper Tables II–III columns)   |
//! | `slam/`       | the PointMap map (top view) and localization      |
//! | `pictures/`   | top views of a crowd session                      |
//! | `annotation/` | annotation quality against the ground truth       |
//! | `sogm/`       | SOGM average precision with baselines, GIFs       |
//! | `nav/`        | the navigation table, box plots and a replay      |
//!
//! In each folder, every top-level `*.md` file (sorted by name) is included as Markdown
//! (tables, headings, lists, paragraphs, code) and every `*.png` / `*.gif` as a picture,
//! captioned from `captions.json` (`{"file.png": "caption"}`) when present. A folder with
//! pictures or JSON but no Markdown gets its `*.json` summaries as tables (objects as
//! key/value rows, nested keys flattened `a.b`, arrays of objects as tables). A folder that
//! is missing or holds none of these is reported as "not run". `DIR/run.json` (written by the
//! demo: mode, wall time) adds a line to the header.
//!
//! Both files are generated from one Markdown text; the HTML is that text rendered by
//! pulldown-cmark (CommonMark with tables), each picture line becoming a `<figure>` with the
//! picture embedded and its caption, raw HTML in the text shown as text.

use crate::error::{Result, Within};
use crate::refuse;
use base64::Engine as _;
use pulldown_cmark::{Alignment, CowStr, Event, HeadingLevel, LinkType, Options, Parser, Tag, TagEnd};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One section of the report: a stage folder.
#[derive(Debug, Clone, Copy)]
struct Section {
    folder: &'static str,
    title: &'static str,
    about: &'static str,
    missing: &'static str,
}

const SECTIONS: [Section; 6] = [
    Section {
        folder: "dataset",
        title: "Dataset",
        about: "The recorded sessions with the columns of the paper's Tables II–III: duration, number of \
                frames Nf, millions of points, DynF (share of labelled frames with dynamic points) and DynP \
                (share of dynamic points).",
        missing: "`foresee demo` records the sessions and writes this table in `dataset/`.",
    },
    Section {
        folder: "slam",
        title: "Map and localization (PointMap)",
        about: "SLAM with loop closure on the mapping session, then a crowd session localized on the map; \
                trajectory errors against the simulator's true poses.",
        missing: "`foresee demo` builds the map and writes its summary in `slam/`.",
    },
    Section {
        folder: "pictures",
        title: "Pictures of a crowd session",
        about: "Top views of a crowd session: walls and furniture, the people and their recent tracks, the \
                robot, and the current lidar points coloured by their true label.",
        missing: "`foresee demo` draws these in `pictures/`.",
    },
    Section {
        folder: "annotation",
        title: "Automatic annotation against ground truth",
        about: "Quality of the automatic labels (ground, permanent, movable, dynamic) against the simulator's \
                ground truth.",
        missing: "`foresee demo` annotates the crowd sessions and writes this table in `annotation/` (`foresee annotate … --eval` evaluates any root).",
    },
    Section {
        folder: "sogm",
        title: "SOGM prediction: average precision with baselines",
        about: "Average precision of the predicted spatiotemporal occupancy grid maps at 1, 2 and 3 s and in \
                total, for the network and the baselines, and predictions in the paper's style (red now → \
                yellow at the horizon).",
        missing: "`foresee demo` trains the network and evaluates it in `sogm/` (`foresee train`, `foresee eval sogm`).",
    },
    Section {
        folder: "nav",
        title: "Navigation comparison",
        about: "Closed-loop navigation among the crowd with each method: mean ± std of each metric over the \
                runs, box plots in the style of the paper's Figs. 10–11, and a replay of one run.",
        missing: "Skipped with `--quick` (run the demo without `--quick`, or `foresee nav experiment`).",
    },
];

/// Where the report was written.
#[derive(Debug, Clone)]
pub struct ReportPaths {
    /// `DIR/report/index.html`.
    pub html: PathBuf,
    /// `DIR/report/report.md`.
    pub markdown: PathBuf,
    /// Sections with results.
    pub sections_run: usize,
    /// Sections reported as not run.
    pub sections_missing: usize,
}

/// A picture to embed: its name under `img/` and its bytes.
struct Picture {
    bytes: Vec<u8>,
    mime: &'static str,
}

fn mime_of(path: &Path) -> Option<&'static str> {
    match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
        "png" => Some("image/png"),
        "gif" => Some("image/gif"),
        "jpg" | "jpeg" => Some("image/jpeg"),
        _ => None,
    }
}

fn sorted_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.is_file()).collect())
        .unwrap_or_default();
    files.sort();
    files
}

fn read_captions(dir: &Path) -> BTreeMap<String, String> {
    std::fs::read_to_string(dir.join("captions.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<BTreeMap<String, String>>(&t).ok())
        .unwrap_or_default()
}

/// Demotes Markdown headings by `levels` (a stage's `# Title` becomes a subsection).
fn demote_headings(md: &str, levels: usize) -> String {
    let mut out = String::new();
    let mut in_code = false;
    for line in md.lines() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
        }
        if !in_code && line.starts_with('#') {
            out.push_str(&"#".repeat(levels));
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

fn run_line(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join("run.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let mut parts = Vec::new();
    if let Some(m) = v.get("mode").and_then(|m| m.as_str()) {
        parts.push(format!("mode **{m}**"));
    }
    if let Some(w) = v.get("wall_s").and_then(serde_json::Value::as_f64) {
        if v.get("resumed").and_then(serde_json::Value::as_bool) == Some(true) {
            parts.push(format!("wall time {w:.0} s (resumed: the stages whose outputs existed were skipped)"));
        } else {
            parts.push(format!("wall time {w:.0} s"));
        }
    }
    if let Some(c) = v.get("cores").and_then(serde_json::Value::as_u64) {
        parts.push(format!("{c} cores"));
    }
    let stages: Vec<String> = v
        .get("stages_s")
        .and_then(serde_json::Value::as_array)
        .into_iter()
        .flatten()
        .filter_map(|s| Some(format!("{}: {:.0} s", s.get("stage")?.as_u64()?, s.get("wall_s")?.as_f64()?)))
        .collect();
    if !stages.is_empty() {
        parts.push(format!("stage times {}", stages.join(" · ")));
    }
    (!parts.is_empty()).then(|| format!("Demo run: {}.", parts.join(", ")))
}

/// Builds the report's Markdown and the pictures it references (`img/<name>`).
fn build(dir: &Path) -> Result<(String, BTreeMap<String, Picture>, usize)> {
    let mut md = String::from("# foresee demo report\n\n");
    let _ = writeln!(
        md,
        "Self-supervised prediction of dynamic scenes and risk-aware navigation (after Thomas, Zhang, \
         Barfoot, T-RO 2022), on the built-in Atrium world. Demo folder: `{}`; foresee {}.\n",
        dir.display(),
        env!("CARGO_PKG_VERSION")
    );
    if let Some(line) = run_line(dir) {
        let _ = writeln!(md, "{line}\n");
    }
    let mut pictures = BTreeMap::new();
    let mut run = 0;
    let mut status = String::new();
    let mut body = String::new();
    for (i, s) in SECTIONS.iter().enumerate() {
        let folder = dir.join(s.folder);
        let files = sorted_files(&folder);
        let mut texts = Vec::new();
        for t in files.iter().filter(|p| p.extension().is_some_and(|e| e == "md")) {
            let text = std::fs::read_to_string(t).within_with(|| format!("reading {}", t.display()))?;
            texts.push(demote_headings(text.trim_end(), 2));
        }
        if texts.is_empty() {
            // a stage that wrote JSON only: its summaries as tables
            for t in files.iter().filter(|p| p.extension().is_some_and(|e| e == "json")) {
                if t.file_name().is_some_and(|n| n == "captions.json") {
                    continue;
                }
                let text = std::fs::read_to_string(t).within_with(|| format!("reading {}", t.display()))?;
                let name = t.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                match serde_json::from_str::<serde_json::Value>(&text) {
                    Ok(v) => texts.push(json_markdown(&name, &v)),
                    Err(e) => texts.push(format!("`{name}`: not valid JSON ({e})")),
                }
            }
        }
        let mut images: Vec<&PathBuf> = files.iter().filter(|p| mime_of(p).is_some()).collect();
        // still pictures before animations, then by name
        images.sort_by_key(|p| (mime_of(p) == Some("image/gif"), p.to_path_buf()));
        let _ = writeln!(body, "## {}. {}\n", i + 1, s.title);
        let _ = writeln!(body, "{}\n", s.about);
        if texts.is_empty() && images.is_empty() {
            let _ = writeln!(body, "**Not run.** {}\n", s.missing);
            let _ = writeln!(status, "| {}. {} | not run |", i + 1, s.title);
            continue;
        }
        run += 1;
        let plural = |n: usize, what: &str| format!("{n} {what}{}", if n == 1 { "" } else { "s" });
        let _ = writeln!(
            status,
            "| {}. {} | {}, {} |",
            i + 1,
            s.title,
            plural(texts.len(), "table"),
            plural(images.len(), "picture")
        );
        for t in texts {
            body.push_str(&t);
            body.push_str("\n\n");
        }
        let captions = read_captions(&folder);
        for p in images {
            let file = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let bytes = std::fs::read(p).within_with(|| format!("reading {}", p.display()))?;
            let name = format!("{}-{}", s.folder, sanitize(&file));
            let caption = captions.get(&file).cloned().unwrap_or_else(|| file.clone());
            let _ = writeln!(body, "![{}](img/{name})\n", caption.replace(['[', ']', '\n'], " "));
            pictures.insert(name, Picture { bytes, mime: mime_of(p).unwrap_or("image/png") });
        }
    }
    md.push_str("| Section | Status |\n|---|---|\n");
    md.push_str(&status);
    md.push('\n');
    md.push_str(&body);
    Ok((md, pictures, run))
}

/// A JSON value as one table cell.
fn json_cell(v: &serde_json::Value) -> String {
    use serde_json::Value;
    let text = match v {
        Value::Null => "-".to_string(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.to_string(),
            (None, Some(f)) if f != 0.0 && (f.abs() >= 1e5 || f.abs() < 1e-3) => format!("{f:.3e}"),
            (None, Some(f)) => format!("{f:.4}").trim_end_matches('0').trim_end_matches('.').to_string(),
            _ => n.to_string(),
        },
        Value::String(s) => s.clone(),
        Value::Array(a) if a.iter().all(|x| !x.is_object() && !x.is_array()) => {
            let mut items: Vec<String> = a.iter().take(12).map(json_cell).collect();
            if a.len() > 12 {
                items.push(format!("… ({} in all)", a.len()));
            }
            items.join(", ")
        }
        other => {
            let t = other.to_string();
            if t.chars().count() > 80 { format!("{}…", t.chars().take(80).collect::<String>()) } else { t }
        }
    };
    text.replace('|', "/").replace('\n', " ")
}

/// Flattens nested objects into `a.b.c` keys (arrays of objects are kept as values).
fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, serde_json::Value)>) {
    match v {
        serde_json::Value::Object(m) if !m.is_empty() => {
            for (k, x) in m {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&key, x, out);
            }
        }
        _ => out.push((prefix.to_string(), v.clone())),
    }
}

fn rows_table(rows: &[serde_json::Value]) -> String {
    let flat: Vec<Vec<(String, serde_json::Value)>> = rows
        .iter()
        .map(|r| {
            let mut f = Vec::new();
            flatten("", r, &mut f);
            f
        })
        .collect();
    let mut columns: Vec<String> = Vec::new();
    for f in &flat {
        for (k, _) in f {
            if !columns.contains(k) && columns.len() < 16 {
                columns.push(k.clone());
            }
        }
    }
    let mut md = format!("| {} |\n|{}\n", columns.join(" | "), "---|".repeat(columns.len()));
    for f in flat.iter().take(200) {
        let cells: Vec<String> = columns
            .iter()
            .map(|c| f.iter().find(|(k, _)| k == c).map_or_else(|| "-".to_string(), |(_, v)| json_cell(v)))
            .collect();
        let _ = writeln!(md, "| {} |", cells.join(" | "));
    }
    md
}

/// A stage's JSON summary as Markdown: an array of objects as a table, an object as a
/// key/value table (nested objects flattened), its arrays of objects as tables of their own.
fn json_markdown(name: &str, v: &serde_json::Value) -> String {
    let is_rows =
        |v: &serde_json::Value| v.as_array().is_some_and(|a| !a.is_empty() && a.iter().all(|x| x.is_object()));
    let mut md = format!("`{name}`:\n\n");
    if is_rows(v) {
        md.push_str(&rows_table(v.as_array().map(Vec::as_slice).unwrap_or_default()));
        return md;
    }
    let mut flat = Vec::new();
    flatten("", v, &mut flat);
    let (tables, scalars): (Vec<_>, Vec<_>) = flat.into_iter().partition(|(_, x)| is_rows(x));
    if !scalars.is_empty() {
        md.push_str("| Key | Value |\n|---|---|\n");
        for (k, x) in &scalars {
            let _ = writeln!(md, "| {} | {} |", if k.is_empty() { "value" } else { k }, json_cell(x));
        }
    }
    for (k, x) in &tables {
        let _ = write!(md, "\n`{k}`:\n\n{}", rows_table(x.as_array().map(Vec::as_slice).unwrap_or_default()));
    }
    md
}

fn sanitize(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_') { c } else { '_' }).collect()
}

/// Writes `DIR/report/index.html` and `DIR/report/report.md` (+ `img/`) atomically.
pub fn write_report(dir: &Path) -> Result<ReportPaths> {
    let (md, pictures, run) = build(dir)?;
    let out = dir.join("report");
    let img = out.join("img");
    for (name, p) in &pictures {
        let path = img.join(name);
        if std::fs::read(&path).ok().as_deref() != Some(p.bytes.as_slice()) {
            foresee_io::atomic::write_bytes_atomic(&path, &p.bytes)
                .within_with(|| format!("writing {}", path.display()))?;
        }
    }
    // pictures of an earlier report that this one no longer shows
    for old in sorted_files(&img) {
        let name = old.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if !pictures.contains_key(&name) {
            let _ = std::fs::remove_file(&old);
        }
    }
    let html = to_html(&md, &pictures);
    let paths = ReportPaths {
        html: out.join("index.html"),
        markdown: out.join("report.md"),
        sections_run: run,
        sections_missing: SECTIONS.len() - run,
    };
    foresee_io::atomic::write_bytes_atomic(&paths.markdown, md.as_bytes())
        .within_with(|| format!("writing {}", paths.markdown.display()))?;
    foresee_io::atomic::write_bytes_atomic(&paths.html, html.as_bytes())
        .within_with(|| format!("writing {}", paths.html.display()))?;
    Ok(paths)
}

/// The report of a demo folder that holds stage outputs ([`write_report`]); a path that is
/// not a folder, or a folder without any stage folder, is refused.
pub fn report(dir: &Path) -> Result<ReportPaths> {
    if !dir.is_dir() {
        refuse!("{}: not a folder (give the --out folder of `foresee demo`)", dir.display());
    }
    if !SECTIONS.iter().any(|s| dir.join(s.folder).is_dir()) {
        let folders: Vec<String> = SECTIONS.iter().map(|s| format!("{}/", s.folder)).collect();
        refuse!(
            "{}: no stage outputs (expected at least one of {}, as `foresee demo --out {}` writes them)",
            dir.display(),
            folders.join(", "),
            dir.display()
        );
    }
    write_report(dir)
}

// ---------------------------------------------------------------------------------------
// Markdown → HTML (pulldown-cmark, CommonMark with tables)

const CSS: &str = "body{font-family:-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;max-width:1100px;\
margin:2em auto;padding:0 1.5em;color:#222;line-height:1.45;background:#fff}\
h1{border-bottom:3px solid #c0392b;padding-bottom:.3em}h2{margin-top:2em;border-bottom:1px solid #ccc;\
padding-bottom:.2em;color:#1a3c6e}h3,h4,h5{color:#333}\
table{border-collapse:collapse;margin:1em 0;font-size:.9em}th,td{border:1px solid #bbb;padding:.3em .6em}\
th{background:#eef2f7;text-align:left}tr:nth-child(even) td{background:#f8f8f8}td.num{text-align:right;\
font-variant-numeric:tabular-nums}code{background:#f0f0f0;padding:0 .25em;border-radius:3px;font-size:.92em}\
pre{background:#f5f5f5;padding:.8em;overflow-x:auto;border:1px solid #ddd}pre code{background:none}\
figure{margin:1.2em 0;display:inline-block;vertical-align:top;max-width:100%}\
figure img{max-width:100%;border:1px solid #ccc;image-rendering:auto}\
figcaption{font-size:.85em;color:#555;margin-top:.3em;max-width:800px}strong{color:#8b1a1a}";

/// A heading's anchor: its text in lower case, runs of other characters as one `-`.
fn slug(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('-') && !out.is_empty() {
            out.push('-');
        }
    }
    out.trim_end_matches('-').to_string()
}

/// A number, a percentage, a duration, `mean ± std`: right-aligned (no letters in it).
fn looks_numeric(cell: &str) -> bool {
    let t = cell.trim_start_matches(['-', '+', '−']);
    t.chars().next().is_some_and(|c| c.is_ascii_digit()) && !t.chars().any(char::is_alphabetic)
}

/// The picture an image source names (`img/<name>` or `<name>`).
fn picture_of<'p>(src: &str, pictures: &'p BTreeMap<String, Picture>) -> Option<&'p Picture> {
    pictures.get(src.strip_prefix("img/").unwrap_or(src))
}

fn data_uri(p: &Picture) -> String {
    format!("data:{};base64,{}", p.mime, base64::engine::general_purpose::STANDARD.encode(&p.bytes))
}

/// Raw HTML in the Markdown is shown as text: the page holds only what the report writes.
fn raw_html_as_text(e: Event<'_>) -> Event<'_> {
    match e {
        Event::Html(t) | Event::InlineHtml(t) => Event::Text(t),
        Event::Start(Tag::HtmlBlock) => Event::Start(Tag::Paragraph),
        Event::End(TagEnd::HtmlBlock) => Event::End(TagEnd::Paragraph),
        e => e,
    }
}

/// The index of the event that closes the element opened at `events[start]`.
fn closing(events: &[Event<'_>], start: usize) -> usize {
    let mut depth = 0usize;
    for (i, e) in events.iter().enumerate().skip(start) {
        match e {
            Event::Start(_) => depth += 1,
            Event::End(_) => {
                depth = depth.saturating_sub(1);
                if depth == 0 {
                    return i;
                }
            }
            _ => {}
        }
    }
    events.len().saturating_sub(1)
}

/// The text of some events (text and code spans), without markup.
fn plain_text(events: &[Event<'_>]) -> String {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Text(t) | Event::Code(t) => Some(t.as_ref()),
            Event::SoftBreak | Event::HardBreak => Some(" "),
            _ => None,
        })
        .collect()
}

/// An embedded image: `alt` are the events of its description (the alt text).
fn image<'a>(p: &Picture, alt: &[Event<'a>], out: &mut Vec<Event<'a>>) {
    out.push(Event::Start(Tag::Image {
        link_type: LinkType::Inline,
        dest_url: data_uri(p).into(),
        title: CowStr::Borrowed(""),
        id: CowStr::Borrowed(""),
    }));
    out.extend(alt.iter().cloned());
    out.push(Event::End(TagEnd::Image));
}

/// The report's Markdown as HTML events, adapted to the page: a paragraph holding only a
/// known picture becomes a `<figure>` (the picture as a data URI, its description as the
/// caption), any other image is embedded when known and named as missing otherwise,
/// headings get an `id`, body cells that look numeric get `class="num"`, and links outside
/// the page are kept as their text followed by their address.
fn page_events<'a>(md: &'a str, pictures: &BTreeMap<String, Picture>) -> Vec<Event<'a>> {
    let parsed: Vec<Event<'a>> = Parser::new_ext(md, Options::ENABLE_TABLES).map(raw_html_as_text).collect();
    let mut out = Vec::with_capacity(parsed.len());
    let mut in_head = false;
    // for each open link: `None` when kept, else the address to show after its text
    let mut links: Vec<Option<String>> = Vec::new();
    let mut i = 0;
    while i < parsed.len() {
        match &parsed[i] {
            Event::Start(Tag::Paragraph) => {
                let known = match parsed.get(i + 1) {
                    Some(Event::Start(Tag::Image { dest_url, .. })) => picture_of(dest_url, pictures),
                    _ => None,
                };
                let end = known.map(|_| closing(&parsed, i + 1));
                if let (Some(p), Some(end)) = (known, end)
                    && matches!(parsed.get(end + 1), Some(Event::End(TagEnd::Paragraph)))
                {
                    let alt = &parsed[i + 2..end];
                    out.push(Event::Html("<figure>".into()));
                    image(p, alt, &mut out);
                    out.push(Event::Html("<figcaption>".into()));
                    out.extend(
                        alt.iter()
                            .filter(|e| {
                                !matches!(
                                    e,
                                    Event::Start(Tag::Link { .. } | Tag::Image { .. })
                                        | Event::End(TagEnd::Link | TagEnd::Image)
                                )
                            })
                            .cloned(),
                    );
                    out.push(Event::Html("</figcaption></figure>\n".into()));
                    i = end + 2;
                    continue;
                }
                out.push(Event::Start(Tag::Paragraph));
            }
            Event::Start(Tag::Image { dest_url, .. }) => {
                let end = closing(&parsed, i);
                match picture_of(dest_url, pictures) {
                    Some(p) => image(p, &parsed[i + 1..end], &mut out),
                    None => out.push(Event::Text(format!("[missing picture: {dest_url}]").into())),
                }
                i = end + 1;
                continue;
            }
            Event::Start(Tag::Heading { level, id: None, classes, attrs }) => {
                let text = plain_text(&parsed[i + 1..closing(&parsed, i)]);
                out.push(Event::Start(Tag::Heading {
                    level: *level,
                    id: Some(slug(&text).into()),
                    classes: classes.clone(),
                    attrs: attrs.clone(),
                }));
            }
            // the columns' alignment is left to the stylesheet (`td.num`)
            Event::Start(Tag::Table(alignments)) => {
                out.push(Event::Start(Tag::Table(vec![Alignment::None; alignments.len()])));
            }
            e @ Event::Start(Tag::TableHead) => {
                in_head = true;
                out.push(e.clone());
            }
            e @ Event::End(TagEnd::TableHead) => {
                in_head = false;
                out.push(e.clone());
            }
            Event::Start(Tag::TableCell) if !in_head => {
                let numeric = looks_numeric(plain_text(&parsed[i + 1..closing(&parsed, i)]).trim());
                out.push(Event::Html(if numeric { "<td class=\"num\">" } else { "<td>" }.into()));
            }
            Event::End(TagEnd::TableCell) if !in_head => out.push(Event::Html("</td>".into())),
            e @ Event::Start(Tag::Link { link_type, dest_url, .. }) => {
                if dest_url.starts_with('#') {
                    links.push(None);
                    out.push(e.clone());
                } else {
                    let autolink = matches!(link_type, LinkType::Autolink | LinkType::Email);
                    links.push(Some(if autolink { String::new() } else { format!(" ({dest_url})") }));
                }
            }
            e @ Event::End(TagEnd::Link) => match links.pop().flatten() {
                None => out.push(e.clone()),
                Some(address) if address.is_empty() => {}
                Some(address) => out.push(Event::Text(address.into())),
            },
            e => out.push(e.clone()),
        }
        i += 1;
    }
    out
}

/// Converts the report's Markdown to a self-contained HTML page.
fn to_html(md: &str, pictures: &BTreeMap<String, Picture>) -> String {
    let events = page_events(md, pictures);
    let title = events
        .iter()
        .position(|e| matches!(e, Event::Start(Tag::Heading { level: HeadingLevel::H1, .. })))
        .map(|i| plain_text(&events[i + 1..closing(&events, i)]))
        .unwrap_or_else(|| "report".to_string());
    let mut out = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>",
    );
    pulldown_cmark::html::push_html(&mut out, std::iter::once(Event::Text(title.into())));
    let _ = write!(out, "</title>\n<style>{CSS}</style>\n</head>\n<body>\n");
    pulldown_cmark::html::push_html(&mut out, events.into_iter());
    out.push_str("</body>\n</html>\n");
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// The text between `from` and the next `to` after it.
    fn between<'h>(html: &'h str, from: &str, to: &str) -> &'h str {
        let start = html.find(from).unwrap_or_else(|| panic!("no '{from}' in {html}")) + from.len();
        let len = html[start..].find(to).unwrap_or_else(|| panic!("no '{to}' after '{from}'"));
        &html[start..start + len]
    }

    #[test]
    fn tables_render_with_header_body_and_numeric_cells() {
        let md = "| a | b |\n|---|---:|\n| x | 1.5 |\n| **y** | −2 ± 0.5 |\n| z | 3 m |\n";
        let html = to_html(md, &BTreeMap::new());
        let table = between(&html, "<table>", "</table>");
        assert_eq!(table.matches("<tr>").count(), 4, "{table}");
        assert_eq!(table.matches("<th>").count(), 2, "{table}");
        assert_eq!(table.matches("<td").count(), 6, "{table}");
        assert_eq!(table.matches("<td class=\"num\">").count(), 2, "{table}");
        assert!(table.starts_with("<thead><tr><th>a</th><th>b</th></tr></thead><tbody>\n"), "{table}");
        assert!(table.contains("<tr><td>x</td><td class=\"num\">1.5</td></tr>"), "{table}");
        assert!(table.contains("<tr><td><strong>y</strong></td><td class=\"num\">−2 ± 0.5</td></tr>"), "{table}");
        assert!(table.contains("<tr><td>z</td><td>3 m</td></tr>"), "{table}");
        assert!(!table.contains("style="), "alignment is left to the stylesheet: {table}");
    }

    #[test]
    fn headings_get_anchors_and_the_first_one_titles_the_page() {
        let md = "# T <1>\n\n## 2. Map & localization\n\ntext\n\n### `code` head\n";
        let html = to_html(md, &BTreeMap::new());
        assert_eq!(between(&html, "<title>", "</title>"), "T &lt;1&gt;");
        assert_eq!(
            between(&html, "<body>\n", "</body>"),
            "<h1 id=\"t-1\">T &lt;1&gt;</h1>\n<h2 id=\"2-map-localization\">2. Map &amp; localization</h2>\n\
             <p>text</p>\n<h3 id=\"code-head\"><code>code</code> head</h3>\n"
        );
        assert_eq!(to_html("no heading\n", &BTreeMap::new()).matches("<title>report</title>").count(), 1);
    }

    #[test]
    fn special_characters_raw_html_and_outside_links_are_text() {
        let md = "a < b & c > \"d\" **bold** `c<d>`\n\n<script>alert(1)</script>\n\n\
                  see [the paper](https://example.invalid/p?a=1&b=2) and <https://example.invalid>, \
                  [here](#sec) <b>x</b>\n\n- one\n- two\n\n```\nx < y\n```\n";
        let html = to_html(md, &BTreeMap::new());
        let body = between(&html, "<body>\n", "</body>");
        assert!(
            body.contains("<p>a &lt; b &amp; c &gt; \"d\" <strong>bold</strong> <code>c&lt;d&gt;</code></p>"),
            "{body}"
        );
        assert!(body.contains("<p>&lt;script&gt;alert(1)&lt;/script&gt;\n</p>"), "{body}");
        assert!(body.contains("&lt;b&gt;x&lt;/b&gt;"), "{body}");
        assert!(!body.contains("<script") && !body.contains("<b>"), "{body}");
        assert!(
            body.contains("see the paper (https://example.invalid/p?a=1&amp;b=2) and https://example.invalid, "),
            "{body}"
        );
        assert_eq!(body.matches("<a ").count(), 1, "only the in-page link: {body}");
        assert!(body.contains("<a href=\"#sec\">here</a>"), "{body}");
        assert!(body.contains("<ul>\n<li>one</li>\n<li>two</li>\n</ul>"), "{body}");
        assert!(body.contains("<pre><code>x &lt; y\n</code></pre>"), "{body}");
    }

    #[test]
    fn a_picture_line_becomes_a_figure_whose_data_uri_decodes_to_the_file() {
        let tmp = tempfile::tempdir().unwrap();
        let nav = tmp.path().join("nav");
        std::fs::create_dir_all(&nav).unwrap();
        // every byte value, and a length that is not a multiple of 3 (padding)
        let bytes: Vec<u8> = (0..=255u8).chain([0x89, b'P', b'N', b'G']).cycle().take(1001).collect();
        std::fs::write(nav.join("comp.png"), &bytes).unwrap();
        std::fs::write(nav.join("captions.json"), r#"{"comp.png": "Box \"plots\" <T_f> & **%C**"}"#).unwrap();
        let paths = write_report(tmp.path()).unwrap();
        assert_eq!((paths.sections_run, paths.sections_missing), (1, 5));
        let html = std::fs::read_to_string(&paths.html).unwrap();
        assert_eq!(html.matches("<figure>").count(), 1, "{html}");
        assert_eq!(html.matches("<img ").count(), 1, "{html}");
        assert!(!html.contains("<p><figure>"), "a figure is not inside a paragraph");
        let figure = between(&html, "<figure>", "</figure>");
        let payload = between(figure, "src=\"data:image/png;base64,", "\"");
        assert_eq!(payload.len(), 1001usize.div_ceil(3) * 4);
        assert_eq!(base64::engine::general_purpose::STANDARD.decode(payload).unwrap(), bytes);
        assert_eq!(between(figure, "alt=\"", "\""), "Box &quot;plots&quot; &lt;T_f&gt; &amp; %C");
        assert_eq!(
            between(figure, "<figcaption>", "</figcaption>"),
            "Box \"plots\" &lt;T_f&gt; &amp; <strong>%C</strong>"
        );
        // the Markdown names the copy under img/, byte for byte the same
        let md = std::fs::read_to_string(&paths.markdown).unwrap();
        assert!(md.contains("![Box \"plots\" <T_f> & **%C**](img/nav-comp.png)\n"), "{md}");
        assert_eq!(std::fs::read(tmp.path().join("report/img/nav-comp.png")).unwrap(), bytes);
    }

    #[test]
    fn a_missing_picture_is_named_not_embedded() {
        let mut pictures = BTreeMap::new();
        pictures.insert("a.gif".to_string(), Picture { bytes: b"GIF89a".to_vec(), mime: "image/gif" });
        let md = "![gone](img/none.png)\n\n![](img/)\n\ntext ![x](img/also.png) and ![y](img/a.gif) inline\n\n\
                  ![outside](https://example.invalid/p.png)\n";
        let html = to_html(md, &pictures);
        let body = between(&html, "<body>\n", "</body>");
        assert!(body.contains("<p>[missing picture: img/none.png]</p>"), "{body}");
        assert!(body.contains("<p>[missing picture: img/]</p>"), "{body}");
        assert!(body.contains("<p>[missing picture: https://example.invalid/p.png]</p>"), "{body}");
        assert!(body.contains("<p>text [missing picture: img/also.png] and <img src=\"data:image/gif;base64,R0lGODlh\" alt=\"y\" /> inline</p>"), "{body}");
        assert_eq!(body.matches("<img ").count(), 1, "{body}");
        assert!(!body.contains("<figure>"), "{body}");
    }

    #[test]
    fn run_line_lists_mode_wall_time_cores_and_stages() {
        let tmp = tempfile::tempdir().unwrap();
        let run = r#"{"mode": "full", "wall_s": 1799.6, "cores": 2,
                      "stages_s": [{"stage": 1, "wall_s": 301.2}, {"stage": 2, "wall_s": 0.4}]}"#;
        std::fs::write(tmp.path().join("run.json"), run).unwrap();
        assert_eq!(
            run_line(tmp.path()).as_deref(),
            Some("Demo run: mode **full**, wall time 1800 s, 2 cores, stage times 1: 301 s · 2: 0 s.")
        );
        assert_eq!(run_line(&tmp.path().join("none")), None);
        let resumed = r#"{"mode": "full", "wall_s": 461.2, "resumed": true, "cores": 2}"#;
        std::fs::write(tmp.path().join("run.json"), resumed).unwrap();
        assert_eq!(
            run_line(tmp.path()).as_deref(),
            Some(
                "Demo run: mode **full**, wall time 461 s (resumed: the stages whose outputs existed were skipped), 2 cores."
            )
        );
    }

    #[test]
    fn json_summaries_become_tables() {
        let v: serde_json::Value = serde_json::from_str(
            r#"{"map": "m", "wall_s": 12.34567, "eval": {"overall": {"coverage": 0.91}},
                "sessions": [{"session": "a", "points": 10}, {"session": "b", "points": 20, "extra": null}]}"#,
        )
        .unwrap();
        let md = json_markdown("quality.json", &v);
        assert!(md.contains("| map | m |") && md.contains("| wall_s | 12.3457 |"), "{md}");
        assert!(md.contains("| eval.overall.coverage | 0.91 |"), "{md}");
        assert!(md.contains("| points | session | extra |") && md.contains("| 20 | b | - |"), "{md}");
        let html = to_html(&md, &BTreeMap::new());
        assert!(html.contains("<td>eval.overall.coverage</td><td class=\"num\">0.91</td>"), "{html}");
    }

    #[test]
    fn headings_are_demoted_outside_code() {
        assert_eq!(demote_headings("# a\n```\n# b\n```\n", 2), "### a\n```\n# b\n```\n");
    }
}
