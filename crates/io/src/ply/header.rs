//! Header parsing: the text from `ply` to `end_header`.

use super::{ElementDef, PlyError, PlyFormat, PlyHeader, PropertyDef, PropertyKind, ScalarType};
use std::path::Path;

/// A header and where the data after it starts.
#[derive(Debug)]
pub(crate) struct ParsedHeader {
    pub header: PlyHeader,
    /// Byte offset of the first data byte (just after the `end_header` line).
    pub data_offset: usize,
    /// Number of header lines, `ply` and `end_header` included.
    pub lines: usize,
}

/// Splits `bytes[pos..]` at the next `\n`: the line without its terminator (and without a
/// trailing `\r`), and the position after the terminator (`None` when no `\n` follows).
fn next_line(bytes: &[u8], pos: usize) -> (&[u8], Option<usize>) {
    let rest = bytes.get(pos..).unwrap_or_default();
    let (line, next) = match rest.iter().position(|&b| b == b'\n') {
        Some(i) => (&rest[..i], Some(pos + i + 1)),
        None => (rest, None),
    };
    (line.strip_suffix(b"\r").unwrap_or(line), next)
}

/// Length of the header (up to and including the `end_header` line terminator) when
/// `bytes` holds all of it.
pub(crate) fn header_len(bytes: &[u8]) -> Option<usize> {
    let mut pos = 0;
    loop {
        let (line, next) = next_line(bytes, pos);
        let next = next?;
        if line.trim_ascii() == b"end_header" {
            return Some(next);
        }
        pos = next;
    }
}

/// The text after a keyword (`comment`, `obj_info`), without the one separating blank.
fn text_after<'l>(line: &'l str, keyword: &str) -> &'l str {
    let rest = line.trim_start().strip_prefix(keyword).unwrap_or_default();
    rest.strip_prefix([' ', '\t']).unwrap_or(rest)
}

/// Parses the header at the start of `bytes`; `path` is only used in errors.
pub(crate) fn parse_header(bytes: &[u8], path: &Path) -> Result<ParsedHeader, PlyError> {
    let magic = bytes.strip_prefix(b"ply").is_some_and(|r| r.is_empty() || r[0] == b'\n' || r.starts_with(b"\r\n"));
    if !magic {
        return Err(PlyError::NotPly { path: path.to_path_buf() });
    }
    let bad = |line: usize, reason: String| PlyError::BadHeader { path: path.to_path_buf(), line, reason };
    let scalar = |line: usize, name: &str| {
        ScalarType::from_name(name).ok_or_else(|| PlyError::UnknownScalarType {
            path: path.to_path_buf(),
            line,
            name: name.to_string(),
        })
    };
    let mut format = None;
    let mut comments = Vec::new();
    let mut obj_info = Vec::new();
    let mut elements: Vec<ElementDef> = Vec::new();
    let (_, mut pos) = next_line(bytes, 0);
    let mut line_no = 1;
    loop {
        let Some(start) = pos.filter(|&p| p < bytes.len()) else {
            return Err(bad(line_no + 1, "the header has no 'end_header' line".into()));
        };
        line_no += 1;
        let (raw, next) = next_line(bytes, start);
        pos = next;
        let line = std::str::from_utf8(raw).map_err(|_| bad(line_no, "header line is not UTF-8 text".into()))?;
        let tokens: Vec<&str> = line.split_ascii_whitespace().collect();
        match tokens.as_slice() {
            [] => {}
            ["end_header"] => {
                let Some(format) = format else {
                    return Err(bad(line_no, "the header has no 'format' line".into()));
                };
                let header = PlyHeader { format, comments, obj_info, elements };
                return Ok(ParsedHeader { header, data_offset: pos.unwrap_or(bytes.len()), lines: line_no });
            }
            ["comment", ..] => comments.push(text_after(line, "comment").to_string()),
            ["obj_info", ..] => obj_info.push(text_after(line, "obj_info").to_string()),
            ["format", rest @ ..] => {
                if format.is_some() {
                    return Err(bad(line_no, "second 'format' line".into()));
                }
                format = match rest {
                    [name, "1.0"] => PlyFormat::from_name(name),
                    _ => None,
                };
                if format.is_none() {
                    let format = rest.join(" ");
                    return Err(PlyError::UnknownFormat { path: path.to_path_buf(), line: line_no, format });
                }
            }
            ["element", name, count] => {
                let count: u64 = count
                    .parse()
                    .map_err(|_| bad(line_no, format!("element '{name}' has an invalid row count '{count}'")))?;
                if elements.iter().any(|e| e.name == *name) {
                    return Err(bad(line_no, format!("second element called '{name}'")));
                }
                elements.push(ElementDef { name: name.to_string(), count, properties: Vec::new() });
            }
            ["element", ..] => return Err(bad(line_no, "expected 'element <name> <count>'".into())),
            ["property", rest @ ..] => {
                let (kind, name) = match rest {
                    ["list", count, item, name] => {
                        let count = scalar(line_no, count)?;
                        if count.is_float() {
                            return Err(bad(line_no, format!("list length type must be an integer type, not {count}")));
                        }
                        (PropertyKind::List { count, item: scalar(line_no, item)? }, *name)
                    }
                    ["list", ..] => return Err(bad(line_no, "expected 'property list <count> <item> <name>'".into())),
                    [ty, name] => (PropertyKind::Scalar(scalar(line_no, ty)?), *name),
                    _ => return Err(bad(line_no, "expected 'property <type> <name>'".into())),
                };
                let Some(element) = elements.last_mut() else {
                    return Err(bad(line_no, "property before any element".into()));
                };
                if element.property(name).is_some() {
                    return Err(bad(line_no, format!("second property '{name}' in element '{}'", element.name)));
                }
                element.properties.push(PropertyDef { name: name.to_string(), kind });
            }
            [keyword, ..] => return Err(bad(line_no, format!("unknown header keyword '{keyword}'"))),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<ParsedHeader, PlyError> {
        parse_header(text.as_bytes(), Path::new("t.ply"))
    }

    #[test]
    fn parses_a_full_header() {
        let text = "ply\r\nformat binary_big_endian 1.0\ncomment made by  hand\nobj_info scanner 1\n\
                    element vertex 3\nproperty float32 x\nproperty uchar r\nelement face 1\n\
                    property list uint8 int32 vertex_indices\nend_header\nDATA";
        let h = parse(text).unwrap();
        assert_eq!(h.header.format, PlyFormat::BinaryBigEndian);
        assert_eq!(h.header.comments, vec!["made by  hand"]);
        assert_eq!(h.header.obj_info, vec!["scanner 1"]);
        assert_eq!(h.header.elements.len(), 2);
        assert_eq!(h.header.elements[0].fixed_stride(), Some(5));
        assert_eq!(h.header.elements[1].fixed_stride(), None);
        assert_eq!(
            h.header.elements[1].properties[0].kind,
            PropertyKind::List { count: ScalarType::U8, item: ScalarType::I32 }
        );
        assert_eq!(&text.as_bytes()[h.data_offset..], b"DATA");
        assert_eq!(h.lines, 10);
        assert_eq!(header_len(text.as_bytes()), Some(h.data_offset));
    }

    #[test]
    fn rejects_bad_headers() {
        assert!(matches!(parse("plx\n"), Err(PlyError::NotPly { .. })));
        assert!(matches!(parse("ply\nformat ascii 2.0\nend_header\n"), Err(PlyError::UnknownFormat { line: 2, .. })));
        assert!(matches!(parse("ply\nformat ascii 1.0\n"), Err(PlyError::BadHeader { line: 3, .. })));
        assert!(matches!(parse("ply\nend_header\n"), Err(PlyError::BadHeader { line: 2, .. })));
        let e = parse("ply\nformat ascii 1.0\nelement v 1\nproperty float16 x\nend_header\n");
        assert!(matches!(e, Err(PlyError::UnknownScalarType { line: 4, name, .. }) if name == "float16"));
        let e = parse("ply\nformat ascii 1.0\nelement v -1\nend_header\n");
        assert!(matches!(e, Err(PlyError::BadHeader { line: 3, .. })));
        let e = parse("ply\nformat ascii 1.0\nproperty float x\nend_header\n");
        assert!(matches!(e, Err(PlyError::BadHeader { line: 3, .. })));
        let e = parse("ply\nformat ascii 1.0\nelement v 1\nproperty list float int x\nend_header\n");
        assert!(matches!(e, Err(PlyError::BadHeader { line: 4, .. })));
    }
}
