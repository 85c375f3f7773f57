//! `foresee report DIR` and the quick demo. The report is built from a small fake demo folder
//! (tables and tiny PNGs written here), checked as HTML text and, when a headless browser is
//! installed (`chromium` or `chromium-browser` on PATH), rendered to a screenshot that must
//! not be blank and must show the embedded picture. One `demo --quick` run (the slowest test,
//! run once) feeds the checks of the demo, resuming, `export ply` and DeepSOGM in the loop.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn foresee() -> Command {
    Command::new(env!("CARGO_BIN_EXE_foresee"))
}

// ---------------------------------------------------------------------------------------
// tiny PNG writer (stored deflate blocks) and reader (full inflate), for the test only

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 { (crc >> 1) ^ 0xedb8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

fn adler32(bytes: &[u8]) -> u32 {
    let (mut a, mut b) = (1u32, 0u32);
    for &x in bytes {
        a = (a + u32::from(x)) % 65521;
        b = (b + a) % 65521;
    }
    (b << 16) | a
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend((data.len() as u32).to_be_bytes());
    let mut body = kind.to_vec();
    body.extend(data);
    out.extend(&body);
    out.extend(crc32(&body).to_be_bytes());
}

/// An RGB PNG of `w`×`h` filled by `pixel(x, y)`.
fn png(w: u32, h: u32, pixel: impl Fn(u32, u32) -> [u8; 3]) -> Vec<u8> {
    let mut raw = Vec::new();
    for y in 0..h {
        raw.push(0); // filter: none
        for x in 0..w {
            raw.extend(pixel(x, y));
        }
    }
    let mut z = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = raw.chunks(65535).collect();
    for (i, b) in blocks.iter().enumerate() {
        z.push(u8::from(i + 1 == blocks.len()));
        let n = b.len() as u16;
        z.extend(n.to_le_bytes());
        z.extend((!n).to_le_bytes());
        z.extend(*b);
    }
    z.extend(adler32(&raw).to_be_bytes());
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]); // 8 bit, RGB, deflate, adaptive filter, no interlace
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &z);
    chunk(&mut out, b"IEND", &[]);
    out
}

struct Bits<'a> {
    data: &'a [u8],
    pos: usize,
    bit: u32,
}

impl Bits<'_> {
    fn bit(&mut self) -> u32 {
        let b = (u32::from(self.data[self.pos]) >> self.bit) & 1;
        self.bit += 1;
        if self.bit == 8 {
            self.bit = 0;
            self.pos += 1;
        }
        b
    }
    fn bits(&mut self, n: u32) -> u32 {
        (0..n).fold(0, |acc, i| acc | (self.bit() << i))
    }
}

/// A canonical Huffman code: number of codes per length and symbols in code order.
struct Huffman {
    counts: [u16; 16],
    symbols: Vec<u16>,
}

impl Huffman {
    fn new(lengths: &[u8]) -> Huffman {
        let mut counts = [0u16; 16];
        for &l in lengths {
            counts[l as usize] += 1;
        }
        counts[0] = 0;
        let mut offsets = [0u16; 16];
        for l in 1..16 {
            offsets[l] = offsets[l - 1] + counts[l - 1];
        }
        let mut symbols = vec![0u16; lengths.len()];
        for (s, &l) in lengths.iter().enumerate() {
            if l > 0 {
                symbols[offsets[l as usize] as usize] = s as u16;
                offsets[l as usize] += 1;
            }
        }
        Huffman { counts, symbols }
    }
    fn decode(&self, b: &mut Bits<'_>) -> u16 {
        let (mut code, mut first, mut index) = (0i32, 0i32, 0i32);
        for len in 1..16 {
            code |= b.bit() as i32;
            let count = i32::from(self.counts[len]);
            if code - first < count {
                return self.symbols[(index + code - first) as usize];
            }
            index += count;
            first = (first + count) << 1;
            code <<= 1;
        }
        panic!("invalid Huffman code");
    }
}

const LEN_BASE: [u16; 29] =
    [3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258];
const LEN_EXTRA: [u8; 29] = [0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0];
const DIST_BASE: [u16; 30] = [
    1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537, 2049, 3073, 4097, 6145,
    8193, 12289, 16385, 24577,
];
const DIST_EXTRA: [u8; 30] =
    [0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13];

/// Inflates a zlib stream (RFC 1950/1951).
fn inflate(z: &[u8]) -> Vec<u8> {
    let mut b = Bits { data: &z[2..], pos: 0, bit: 0 };
    let mut out: Vec<u8> = Vec::new();
    loop {
        let last = b.bit() == 1;
        match b.bits(2) {
            0 => {
                if b.bit != 0 {
                    b.bit = 0;
                    b.pos += 1;
                }
                let n = u16::from_le_bytes([b.data[b.pos], b.data[b.pos + 1]]) as usize;
                b.pos += 4;
                out.extend(&b.data[b.pos..b.pos + n]);
                b.pos += n;
            }
            kind @ (1 | 2) => {
                let (lit, dist) = if kind == 1 {
                    let mut l = [8u8; 288];
                    l[144..256].fill(9);
                    l[256..280].fill(7);
                    (Huffman::new(&l), Huffman::new(&[5u8; 30]))
                } else {
                    let hlit = b.bits(5) as usize + 257;
                    let hdist = b.bits(5) as usize + 1;
                    let hclen = b.bits(4) as usize + 4;
                    const ORDER: [usize; 19] = [16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15];
                    let mut cl = [0u8; 19];
                    for &o in ORDER.iter().take(hclen) {
                        cl[o] = b.bits(3) as u8;
                    }
                    let clh = Huffman::new(&cl);
                    let mut lengths = Vec::with_capacity(hlit + hdist);
                    while lengths.len() < hlit + hdist {
                        match clh.decode(&mut b) {
                            s @ 0..=15 => lengths.push(s as u8),
                            16 => {
                                let prev = *lengths.last().unwrap();
                                let n = 3 + b.bits(2);
                                lengths.extend(std::iter::repeat_n(prev, n as usize));
                            }
                            17 => {
                                let n = 3 + b.bits(3);
                                lengths.extend(std::iter::repeat_n(0, n as usize));
                            }
                            _ => {
                                let n = 11 + b.bits(7);
                                lengths.extend(std::iter::repeat_n(0, n as usize));
                            }
                        }
                    }
                    (Huffman::new(&lengths[..hlit]), Huffman::new(&lengths[hlit..]))
                };
                loop {
                    let s = lit.decode(&mut b) as usize;
                    if s < 256 {
                        out.push(s as u8);
                    } else if s == 256 {
                        break;
                    } else {
                        let i = s - 257;
                        let len = LEN_BASE[i] as usize + b.bits(u32::from(LEN_EXTRA[i])) as usize;
                        let d = dist.decode(&mut b) as usize;
                        let back = DIST_BASE[d] as usize + b.bits(u32::from(DIST_EXTRA[d])) as usize;
                        let start = out.len() - back;
                        for k in 0..len {
                            out.push(out[start + k]);
                        }
                    }
                }
            }
            _ => panic!("invalid deflate block type"),
        }
        if last {
            return out;
        }
    }
}

/// Decodes an 8-bit, non-interlaced RGB or RGBA PNG into RGB pixels.
fn decode_png(bytes: &[u8]) -> (u32, u32, Vec<[u8; 3]>) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let (mut pos, mut idat, mut header) = (8, Vec::new(), None);
    while pos + 8 <= bytes.len() {
        let n = u32::from_be_bytes(bytes[pos..pos + 4].try_into().unwrap()) as usize;
        let kind = &bytes[pos + 4..pos + 8];
        let data = &bytes[pos + 8..pos + 8 + n];
        match kind {
            b"IHDR" => header = Some(data.to_vec()),
            b"IDAT" => idat.extend(data),
            b"IEND" => break,
            _ => {}
        }
        pos += 12 + n;
    }
    let h = header.unwrap();
    let (w, ht) = (u32::from_be_bytes(h[0..4].try_into().unwrap()), u32::from_be_bytes(h[4..8].try_into().unwrap()));
    assert_eq!(h[8], 8, "bit depth");
    assert_eq!(h[12], 0, "interlaced PNG");
    let channels = match h[9] {
        2 => 3,
        6 => 4,
        c => panic!("colour type {c}"),
    };
    let raw = inflate(&idat);
    let stride = w as usize * channels;
    let mut prev = vec![0u8; stride];
    let mut pixels = Vec::with_capacity((w * ht) as usize);
    for y in 0..ht as usize {
        let line = &raw[y * (stride + 1)..(y + 1) * (stride + 1)];
        let mut cur = line[1..].to_vec();
        for i in 0..stride {
            let a = if i >= channels { i32::from(cur[i - channels]) } else { 0 };
            let up = i32::from(prev[i]);
            let c = if i >= channels { i32::from(prev[i - channels]) } else { 0 };
            let add = match line[0] {
                0 => 0,
                1 => a,
                2 => up,
                3 => (a + up) / 2,
                4 => {
                    let p = a + up - c;
                    let (pa, pb, pc) = ((p - a).abs(), (p - up).abs(), (p - c).abs());
                    if pa <= pb && pa <= pc {
                        a
                    } else if pb <= pc {
                        up
                    } else {
                        c
                    }
                }
                f => panic!("filter {f}"),
            };
            cur[i] = cur[i].wrapping_add(add as u8);
        }
        pixels.extend(cur.chunks(channels).map(|p| [p[0], p[1], p[2]]));
        prev = cur;
    }
    (w, ht, pixels)
}

fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(c.get(1).copied().unwrap_or(0)) << 8)
            | u32::from(c.get(2).copied().unwrap_or(0));
        for k in 0..4 {
            out.push(if k <= c.len() { A[((n >> (18 - 6 * k)) & 63) as usize] as char } else { '=' });
        }
    }
    out
}

// ---------------------------------------------------------------------------------------
// the fake demo folder

const MAGENTA: [u8; 3] = [255, 0, 255];

/// A demo folder with the dataset table, a navigation table, a box plot (a magenta
/// rectangle with a black frame) with its caption, and nothing for the other stages.
fn fake_demo(dir: &Path) -> Vec<u8> {
    std::fs::create_dir_all(dir.join("dataset")).unwrap();
    std::fs::write(
        dir.join("dataset/table.md"),
        "| Session | Duration | Nf | Mpts | DynF | DynP |\n|---|---:|---:|---:|---:|---:|\n\
         | 2025-01-01_01-00-00 | 0:00:20 | 200 | 6.26 | 0.0 % | 0.0 % |\n\
         | **total** | 0:00:20 | 200 | 6.26 | 0.0 % | 0.0 % |\n",
    )
    .unwrap();
    std::fs::write(dir.join("dataset/dataset.txt"), "plain text, not included\n").unwrap();
    std::fs::create_dir_all(dir.join("nav/runs")).unwrap();
    std::fs::write(
        dir.join("nav/summary.md"),
        "| Method | Runs | Reached | T_f | %C |\n|---|---|---|---|---|\n\
         | NoPreds | 2 | 2 | 41.2 ± 3.0 | 4.1 ± 1.0 |\n| GtSOGM | 2 | 2 | 39.9 ± 2.0 | 1.2 ± 0.5 |\n",
    )
    .unwrap();
    let plot = png(160, 100, |x, y| if x < 4 || y < 4 || x >= 156 || y >= 96 { [0, 0, 0] } else { MAGENTA });
    std::fs::write(dir.join("nav/comp.png"), &plot).unwrap();
    std::fs::write(dir.join("nav/captions.json"), r#"{"comp.png": "Box plots <T_f> & %C"}"#).unwrap();
    std::fs::write(dir.join("run.json"), r#"{"mode": "quick", "wall_s": 12.5, "cores": 2}"#).unwrap();
    plot
}

fn report(dir: &Path) -> (String, String) {
    let out = foresee().arg("report").arg(dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let html = std::fs::read_to_string(dir.join("report/index.html")).unwrap();
    let md = std::fs::read_to_string(dir.join("report/report.md")).unwrap();
    (html, md)
}

const VOID: [&str; 6] = ["meta", "img", "br", "hr", "link", "input"];

/// Checks that every non-void element is closed in order; returns the element names seen.
fn check_nesting(html: &str) -> Vec<String> {
    let mut stack: Vec<String> = Vec::new();
    let mut seen = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find('<') {
        rest = &rest[i + 1..];
        let end = rest.find('>').expect("unclosed tag");
        let tag = &rest[..end];
        rest = &rest[end + 1..];
        if tag.starts_with('!') {
            continue;
        }
        if let Some(name) = tag.strip_prefix('/') {
            let open = stack.pop().unwrap_or_else(|| panic!("</{name}> without an opening tag"));
            assert_eq!(open, name, "<{open}> closed by </{name}>");
        } else {
            let name: String = tag.chars().take_while(|c| c.is_ascii_alphanumeric()).collect();
            assert!(!name.is_empty(), "bad tag <{tag}>");
            seen.push(name.clone());
            if !VOID.contains(&name.as_str()) {
                stack.push(name);
            }
        }
    }
    assert!(stack.is_empty(), "unclosed elements: {stack:?}");
    seen
}

#[test]
fn report_from_a_fake_demo_folder_has_sections_tables_and_the_embedded_picture() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("demo");
    let plot = fake_demo(&dir);
    let (html, md) = report(&dir);

    // structure
    assert!(html.starts_with("<!DOCTYPE html>"), "{}", &html[..80]);
    let tags = check_nesting(&html);
    for t in ["html", "head", "title", "style", "body", "h1", "h2", "table", "thead", "tbody", "figure", "img"] {
        assert!(tags.iter().any(|x| x == t), "no <{t}> in the report");
    }
    // self-contained: no script, no external resource, every picture inline
    for bad in ["<script", "http://", "https://", "<link", "url("] {
        assert!(!html.contains(bad), "the report contains '{bad}'");
    }
    let srcs: Vec<&str> = html.split("src=\"").skip(1).collect();
    assert_eq!(srcs.len(), 1, "one picture expected");
    assert!(srcs.iter().all(|s| s.starts_with("data:image/")), "a picture is not a data URI");
    assert!(html.contains(&format!("src=\"data:image/png;base64,{}\"", base64(&plot))), "comp.png is not embedded");

    // the sections, with data or "not run"
    for title in [
        "1. Dataset",
        "2. Map and localization (PointMap)",
        "4. Automatic annotation against ground truth",
        "5. SOGM prediction: average precision with baselines",
        "6. Navigation comparison",
    ] {
        assert!(html.contains(&format!(">{title}</h2>")), "no section '{title}'");
        assert!(md.contains(&format!("## {title}\n")), "no section '{title}' in the Markdown");
    }
    assert_eq!(html.matches("<strong>Not run.</strong>").count(), 4, "slam, pictures, annotation, sogm");
    assert_eq!(md.matches("**Not run.**").count(), 4);
    assert!(html.contains("<td>NoPreds</td><td class=\"num\">2</td>"), "navigation table");
    assert!(html.contains("<td class=\"num\">41.2 ± 3.0</td>"), "navigation table");
    assert!(html.contains(">2025-01-01_01-00-00</td>"), "dataset table");
    assert!(html.contains("<td><strong>total</strong></td>"), "dataset total row");
    assert!(!html.contains("plain text, not included"));
    assert!(html.contains("<figcaption>Box plots &lt;T_f&gt; &amp; %C</figcaption>"), "caption escaped");
    assert!(html.contains("mode <strong>quick</strong>, wall time 12 s"), "run line");

    // the Markdown references the copied picture
    assert!(md.contains("![Box plots <T_f> & %C](img/nav-comp.png)"), "{md}");
    assert_eq!(std::fs::read(dir.join("report/img/nav-comp.png")).unwrap(), plot);
    // nothing left behind by the atomic writes; a second run gives the same files
    let names: Vec<String> = std::fs::read_dir(dir.join("report"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
    let (html2, md2) = report(&dir);
    assert_eq!((html2, md2), (html, md));
}

#[test]
/// One quick demo (the slowest test, so it runs once) checked by everything that uses it:
/// the report, resuming, the SOGM table and GIF, `export ply` and DeepSOGM in the loop.
fn demo_quick_ends_with_the_report_resumes_and_feeds_export_and_deepsogm() {
    let tmp = tempfile::tempdir().unwrap();
    let run = || foresee().args(["demo", "--quick", "--quiet", "--out"]).arg(tmp.path()).output().unwrap();
    let out = run();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(text.contains("(recorded)"), "{text}");
    assert!(tmp.path().join("report/dataset.txt").exists());
    let html = tmp.path().join("report/index.html");
    assert_eq!(text.lines().last(), Some(format!("report: {}", html.display()).as_str()), "{text}");
    let page = std::fs::read_to_string(&html).unwrap();
    check_nesting(&page);
    for s in ["1. Dataset", "2. Map and localization (PointMap)", "3. Pictures of a crowd session"] {
        assert!(page.contains(&format!(">{s}</h2>")), "{s}");
    }
    // dataset table, SLAM table, the map, the crowd session's top views (PNG, GIF), the
    // annotation map, the training curves and the SOGM prediction GIF
    assert!(page.contains("<td><strong>total</strong></td>"));
    assert!(page.contains("ATE aligned (cm)"));
    assert_eq!(
        page.matches("src=\"data:image/png;base64,").count(),
        4,
        "map, crowd top view, annotation map, training curves"
    );
    assert_eq!(page.matches("src=\"data:image/gif;base64,").count(), 2, "crowd top view, SOGM predictions");
    // with --quick only the navigation comparison is skipped; the annotation and SOGM tables
    // are there
    assert_eq!(page.matches("<strong>Not run.</strong>").count(), 1);
    assert!(page.contains("SOGM cover") && page.contains("Dynamic"), "annotation table");
    assert!(page.contains("SOGM-net") && page.contains("LinSOGM"), "SOGM table");
    let md = std::fs::read_to_string(tmp.path().join("report/report.md")).unwrap();
    assert!(md.contains("](img/slam-map_top.png)"), "{md}");
    assert!(tmp.path().join("report/img/slam-map_top.png").exists());

    let second = run();
    assert!(second.status.success());
    let text = String::from_utf8_lossy(&second.stdout).into_owned();
    assert!(text.contains("exists, skipped") && !text.contains("(recorded)"), "a second run resumes:\n{text}");
    // the quick demo trains the network and evaluates it against the baselines
    let sogm = std::fs::read_to_string(tmp.path().join("sogm/summary.md")).unwrap();
    for m in ["SOGM-net", "Static", "LinSOGM", "GtSOGM"] {
        assert!(sogm.contains(m), "{m} missing:\n{sogm}");
    }
    assert!(tmp.path().join("train/model.bpk").exists());
    assert!(std::fs::read(tmp.path().join("sogm/prediction.gif")).unwrap().starts_with(b"GIF89a"));
    // the SOGM outputs name the weights they come from; other weights redo them
    assert!(!text.contains("redone"), "{text}");
    let digest = tmp.path().join("sogm/checkpoint_digest.txt");
    assert_eq!(std::fs::read_to_string(&digest).unwrap().len(), 16);
    std::fs::write(&digest, "0000000000000000").unwrap();
    let third = run();
    assert!(third.status.success());
    let text = String::from_utf8_lossy(&third.stdout).into_owned();
    assert!(text.contains("summary.md comes from other weights") && text.contains("redone"), "{text}");
    assert!(tmp.path().join("sogm/summary.md").exists() && tmp.path().join("sogm/prediction.gif").exists());
    assert_ne!(std::fs::read_to_string(&digest).unwrap(), "0000000000000000");

    // the annotated validation session (the newest) as a PLY for 3D viewers, with the SOGM
    let mut runs: Vec<String> = std::fs::read_dir(tmp.path().join("data/runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    runs.sort();
    let ply = tmp.path().join("export.ply");
    let out = foresee()
        .args(["export", "ply"])
        .arg(tmp.path().join("data"))
        .arg(runs.last().unwrap())
        .args(["--every", "20", "--sogm-threshold", "0.0", "--checkpoint"])
        .arg(tmp.path().join("train"))
        .arg("--out")
        .arg(&ply)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(text.contains("coloured by label") && text.contains("SOGM cells"), "{text}");
    let bytes = std::fs::read(&ply).unwrap();
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(600)]).into_owned();
    let vertices: usize =
        head.split("element vertex ").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap();
    let edges: usize = head.split("element edge ").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap();
    let body = bytes.len() - head.find("end_header\n").unwrap() - "end_header\n".len();
    assert_eq!(body, vertices * 15 + edges * 8, "{head}");
    // every cell of every step is drawn at threshold 0: 40 × 95 × 95 SOGM points at least
    assert!(vertices > 40 * 95 * 95 && edges > 10, "{vertices} vertices, {edges} edges");

    // DeepSOGM in the closed loop with that network: it needs --checkpoint, then runs
    let nav = tmp.path().join("nav_deep");
    let world = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/small_room.toml");
    let args = ["nav", "experiment", "--world", world, "--methods", "deepsogm", "--runs", "1", "--density", "0.035"];
    let out = foresee().args(args).args(["--quiet", "--out"]).arg(&nav).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--checkpoint"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = foresee()
        .args(args)
        .args(["--seed0", "11", "--quiet", "--checkpoint"])
        .arg(tmp.path().join("train"))
        .arg("--out")
        .arg(&nav)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(nav.join("results.json")).unwrap()).unwrap();
    assert_eq!(v["runs"][0]["method"], "DeepSOGM", "{v}");
    assert!(v["runs"][0]["metrics"]["time_to_finish_s"].as_f64().is_some(), "{v}");

    // DeepSOGM_cal needs the checkpoint's calibration first, and says how to make it
    let cal = ["nav", "experiment", "--world", world, "--methods", "deepsogm,deepsogm_cal", "--runs", "1"];
    let with = |args: &[&str]| {
        foresee()
            .args(args)
            .args(["--density", "0.035", "--seed0", "11", "--quiet", "--checkpoint"])
            .arg(tmp.path().join("train"))
            .arg("--out")
            .arg(&nav)
            .output()
            .unwrap()
    };
    let out = with(&[&args[..6], &["--calibration", "x.json"]].concat());
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("DeepSOGM_cal only"));
    let out = with(&cal);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--calibrate"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = foresee()
        .args(["eval", "sogm"])
        .arg(tmp.path().join("data"))
        .arg("--checkpoint")
        .arg(tmp.path().join("train"))
        .args(["--every", "20", "--quiet", "--calibrate"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = with(&cal);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(nav.join("results.json")).unwrap()).unwrap();
    let methods: Vec<&str> = v["runs"].as_array().unwrap().iter().map(|r| r["method"].as_str().unwrap()).collect();
    assert_eq!(methods, ["DeepSOGM", "DeepSOGM_cal"], "{v}");
}

#[test]
fn report_of_a_missing_folder_fails_clearly() {
    let tmp = tempfile::tempdir().unwrap();
    let out = foresee().arg("report").arg(tmp.path().join("nope")).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a folder"));
}

#[test]
fn an_empty_folder_is_refused_and_missing_stages_are_reported_not_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = foresee().arg("report").arg(tmp.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no stage outputs") && err.contains("dataset/") && err.contains("nav/"), "{err}");
    assert!(!tmp.path().join("report").exists(), "nothing written");
    // one stage folder: the five others are reported as not run
    std::fs::create_dir(tmp.path().join("dataset")).unwrap();
    let (html, _) = report(tmp.path());
    assert_eq!(html.matches("<strong>Not run.</strong>").count(), 6, "an empty stage folder holds no result either");
    std::fs::write(tmp.path().join("dataset").join("summary.md"), "| a | b |\n|---|---|\n| 1 | 2 |\n").unwrap();
    let (html, _) = report(tmp.path());
    assert_eq!(html.matches("<strong>Not run.</strong>").count(), 5);
    check_nesting(&html);
}

#[test]
fn png_helpers_round_trip() {
    let p = png(300, 250, |x, y| [x as u8, y as u8, (x ^ y) as u8]);
    let (w, h, px) = decode_png(&p);
    assert_eq!((w, h), (300, 250));
    assert_eq!(px[7], [7, 0, 7]);
    assert_eq!(px[(100 * 300 + 20) as usize], [20, 100, 20 ^ 100]);
}

fn browser() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        for d in std::env::split_paths(&path) {
            let p = d.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

#[test]
fn report_renders_in_a_headless_browser() {
    let Some(chromium) = browser() else {
        println!("no headless browser (chromium / chromium-browser) on PATH: skipped the browser check");
        return;
    };
    if std::env::var_os("FORESEE_SKIP_BROWSER").is_some() {
        println!("FORESEE_SKIP_BROWSER set: skipped the browser check");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("demo");
    fake_demo(&dir);
    report(&dir);
    let shot = tmp.path().join("screenshot.png");
    let index = std::fs::canonicalize(dir.join("report/index.html")).unwrap();
    let mut child = Command::new(&chromium)
        .args(["--headless", "--disable-gpu", "--no-sandbox", "--hide-scrollbars", "--window-size=1200,2000"])
        .arg(format!("--user-data-dir={}", tmp.path().join("profile").display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", index.display()))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{} did not finish within 120 s", chromium.display());
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(shot.exists(), "{} exited with {status} and wrote no screenshot", chromium.display());
    let bytes = std::fs::read(&shot).unwrap();
    if let Some(keep) = std::env::var_os("FORESEE_REPORT_SCREENSHOT") {
        std::fs::write(keep, &bytes).unwrap();
    }
    let (w, h, px) = decode_png(&bytes);
    assert!(w >= 600 && h >= 600, "screenshot {w}×{h}");
    let first = px[0];
    let differing = px.iter().filter(|p| **p != first).count();
    assert!(
        differing > px.len() / 200,
        "the screenshot is (nearly) one colour: {differing} of {} pixels differ",
        px.len()
    );
    let magenta = px.iter().filter(|p| **p == MAGENTA).count();
    assert!(magenta > 1000, "the embedded picture is not visible: {magenta} magenta pixels");
    println!("browser check: {} rendered {w}×{h}, {magenta} pixels of the embedded picture", chromium.display());
}
