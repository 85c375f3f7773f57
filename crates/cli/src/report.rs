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
//! Both files are generated from one Markdown text; the HTML is that text converted by a
//! small converter here, which replaces each picture line by an embedded `<figure>`.

use anyhow::{Context, Result};
use clap::Args;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Arguments of `report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The demo folder (the `--out` of `foresee demo`).
    pub dir: PathBuf,
}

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
            let text = std::fs::read_to_string(t).with_context(|| format!("reading {}", t.display()))?;
            texts.push(demote_headings(text.trim_end(), 2));
        }
        if texts.is_empty() {
            // a stage that wrote JSON only: its summaries as tables
            for t in files.iter().filter(|p| p.extension().is_some_and(|e| e == "json")) {
                if t.file_name().is_some_and(|n| n == "captions.json") {
                    continue;
                }
                let text = std::fs::read_to_string(t).with_context(|| format!("reading {}", t.display()))?;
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
            let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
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
                .with_context(|| format!("writing {}", path.display()))?;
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
        .with_context(|| format!("writing {}", paths.markdown.display()))?;
    foresee_io::atomic::write_bytes_atomic(&paths.html, html.as_bytes())
        .with_context(|| format!("writing {}", paths.html.display()))?;
    Ok(paths)
}

/// Runs `foresee report DIR`.
pub fn run(a: ReportArgs) -> Result<()> {
    if !a.dir.is_dir() {
        anyhow::bail!("{}: not a folder (give the --out folder of `foresee demo`)", a.dir.display());
    }
    let p = write_report(&a.dir)?;
    println!(
        "report: {} sections with results, {} not run\n  {}\n  {}",
        p.sections_run,
        p.sections_missing,
        p.markdown.display(),
        p.html.display()
    );
    Ok(())
}

// ---------------------------------------------------------------------------------------
// base64 (RFC 4648, standard alphabet, padded)

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Encodes bytes as base64 (standard alphabet, `=` padding).
pub fn base64(bytes: &[u8]) -> String {
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], chunk.get(1).copied().unwrap_or(0), chunk.get(2).copied().unwrap_or(0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        let sextets = [(n >> 18) & 63, (n >> 12) & 63, (n >> 6) & 63, n & 63];
        for (k, s) in sextets.iter().enumerate() {
            if k <= chunk.len() {
                out.push(B64[*s as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------
// Markdown subset → HTML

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

fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

/// Inline Markdown: `code` spans and **bold**; everything else escaped.
fn inline(s: &str) -> String {
    let mut out = String::new();
    for (i, part) in s.split('`').enumerate() {
        if i % 2 == 1 {
            let _ = write!(out, "<code>{}</code>", escape(part));
        } else {
            for (j, p) in part.split("**").enumerate() {
                if j % 2 == 1 {
                    let _ = write!(out, "<strong>{}</strong>", escape(p));
                } else {
                    out.push_str(&escape(p));
                }
            }
        }
    }
    // an odd number of backticks leaves the last span open: it was closed above anyway
    out
}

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

fn cells(line: &str) -> Vec<String> {
    let t = line.trim();
    let t = t.strip_prefix('|').unwrap_or(t);
    let t = t.strip_suffix('|').unwrap_or(t);
    t.split('|').map(|c| c.trim().to_string()).collect()
}

fn is_separator(line: &str) -> bool {
    let c = cells(line);
    !c.is_empty() && c.iter().all(|x| !x.is_empty() && x.chars().all(|ch| matches!(ch, '-' | ':' | ' ')))
}

/// A number, a percentage, a duration, `mean ± std`: right-aligned (no letters in it).
fn looks_numeric(cell: &str) -> bool {
    let t = cell.trim_start_matches(['-', '+', '−']);
    t.chars().next().is_some_and(|c| c.is_ascii_digit()) && !t.chars().any(char::is_alphabetic)
}

fn table_html(lines: &[&str]) -> String {
    let mut out = String::from("<table>\n");
    let (head, rest) =
        if lines.len() > 1 && is_separator(lines[1]) { (Some(lines[0]), &lines[2..]) } else { (None, lines) };
    if let Some(h) = head {
        out.push_str("<thead><tr>");
        for c in cells(h) {
            let _ = write!(out, "<th>{}</th>", inline(&c));
        }
        out.push_str("</tr></thead>\n");
    }
    out.push_str("<tbody>\n");
    for l in rest.iter().filter(|l| !is_separator(l)) {
        out.push_str("<tr>");
        for c in cells(l) {
            if looks_numeric(&c) {
                let _ = write!(out, "<td class=\"num\">{}</td>", inline(&c));
            } else {
                let _ = write!(out, "<td>{}</td>", inline(&c));
            }
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody>\n</table>\n");
    out
}

/// `![caption](img/name)` on a line of its own.
fn picture_line(line: &str) -> Option<(&str, &str)> {
    let rest = line.trim().strip_prefix("![")?;
    let (alt, rest) = rest.split_once("](")?;
    let target = rest.strip_suffix(')')?;
    Some((alt, target))
}

/// Converts the report's Markdown to a self-contained HTML page.
fn to_html(md: &str, pictures: &BTreeMap<String, Picture>) -> String {
    let title = md.lines().find_map(|l| l.strip_prefix("# ")).unwrap_or("report");
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>\n",
        escape(title)
    );
    let lines: Vec<&str> = md.lines().collect();
    let mut i = 0;
    let mut para: Vec<&str> = Vec::new();
    let flush = |para: &mut Vec<&str>, out: &mut String| {
        if !para.is_empty() {
            let _ = writeln!(out, "<p>{}</p>", inline(&para.join(" ")));
            para.clear();
        }
    };
    while i < lines.len() {
        let line = lines[i];
        let t = line.trim();
        if t.is_empty() {
            flush(&mut para, &mut out);
            i += 1;
        } else if t.starts_with("```") {
            flush(&mut para, &mut out);
            i += 1;
            let mut code = String::new();
            while i < lines.len() && !lines[i].trim().starts_with("```") {
                code.push_str(lines[i]);
                code.push('\n');
                i += 1;
            }
            i += 1;
            let _ = writeln!(out, "<pre><code>{}</code></pre>", escape(&code));
        } else if t.starts_with('#') {
            flush(&mut para, &mut out);
            let level = t.chars().take_while(|&c| c == '#').count().min(6);
            let text = t[level..].trim();
            let _ = writeln!(out, "<h{level} id=\"{}\">{}</h{level}>", slug(text), inline(text));
            i += 1;
        } else if t.starts_with('|') {
            flush(&mut para, &mut out);
            let start = i;
            while i < lines.len() && lines[i].trim().starts_with('|') {
                i += 1;
            }
            out.push_str(&table_html(&lines[start..i]));
        } else if t.starts_with("- ") || t.starts_with("* ") {
            flush(&mut para, &mut out);
            out.push_str("<ul>\n");
            while i < lines.len() && (lines[i].trim().starts_with("- ") || lines[i].trim().starts_with("* ")) {
                let _ = writeln!(out, "<li>{}</li>", inline(&lines[i].trim()[2..]));
                i += 1;
            }
            out.push_str("</ul>\n");
        } else if let Some((alt, target)) = picture_line(t) {
            flush(&mut para, &mut out);
            let name = target.strip_prefix("img/").unwrap_or(target);
            match pictures.get(name) {
                Some(p) => {
                    let _ = writeln!(
                        out,
                        "<figure><img src=\"data:{};base64,{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>",
                        p.mime,
                        base64(&p.bytes),
                        escape(alt),
                        inline(alt)
                    );
                }
                None => {
                    let _ = writeln!(out, "<p>[missing picture: {}]</p>", escape(target));
                }
            }
            i += 1;
        } else {
            para.push(t);
            i += 1;
        }
    }
    flush(&mut para, &mut out);
    out.push_str("</body>\n</html>\n");
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        let cases = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (raw, enc) in cases {
            assert_eq!(base64(raw.as_bytes()), enc, "{raw}");
        }
        assert_eq!(base64(&[0xff, 0xfe, 0xfd]), "//79");
    }

    #[test]
    fn markdown_tables_headings_and_escaping() {
        let md = "# T <1>\n\n| a | b |\n|---|---:|\n| x | 1.5 |\n\ntext **bold** `c<d>`\n- one\n- two\n";
        let html = to_html(md, &BTreeMap::new());
        assert!(html.contains("<h1 id=\"t-1\">T &lt;1&gt;</h1>"), "{html}");
        assert!(html.contains("<th>a</th><th>b</th>"), "{html}");
        assert!(html.contains("<td>x</td><td class=\"num\">1.5</td>"), "{html}");
        assert!(html.contains("<strong>bold</strong>") && html.contains("<code>c&lt;d&gt;</code>"), "{html}");
        assert!(html.contains("<li>one</li>\n<li>two</li>"), "{html}");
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
