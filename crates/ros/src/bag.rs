//! A ROS 1 bag (format 2.0) opened for reading its messages, topic by topic.
//!
//! The container is read by the `rosbag` crate (uncompressed, bz2 and lz4 chunks). Before
//! handing the file over, [`Bag::open`] walks its top-level records itself (each is a u32
//! header length, header fields `name=value` each prefixed by a u32 length, a u32 data length
//! and the data): this names the version of a bag of another format, the compression of a
//! chunk no reader here knows, and a bag whose index was never written (a recording that was
//! killed; `rosbag reindex` repairs it).

use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

const MAGIC: &[u8] = b"#ROSBAG V";
const VERSION: &[u8] = b"#ROSBAG V2.0\n";
const OP_BAG_HEADER: u8 = 0x03;
const OP_CHUNK: u8 = 0x05;
/// Chunk compressions the container reader decodes.
pub const COMPRESSIONS: [&str; 3] = ["none", "bz2", "lz4"];

/// Why a bag cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// No file at the path.
    #[error("{path}: no such bag file")]
    NotFound {
        /// The path.
        path: PathBuf,
    },
    /// The file does not start like a ROS bag.
    #[error("{path}: not a ROS bag (it starts with {start:?}, a ROS 1 bag starts with \"#ROSBAG V2.0\")")]
    NotABag {
        /// The path.
        path: PathBuf,
        /// Its first bytes, as text.
        start: String,
    },
    /// A ROS bag of another format version.
    #[error("{path}: ROS bag format {version}; only format 2.0 (ROS 1 since 1.2) is read")]
    Version {
        /// The path.
        path: PathBuf,
        /// The version it states.
        version: String,
    },
    /// A chunk compressed with an unknown method.
    #[error("{path}: chunk at offset {offset} has compression '{compression}' (known: none, bz2, lz4)")]
    UnknownCompression {
        /// The path.
        path: PathBuf,
        /// The chunk record's offset.
        offset: u64,
        /// Its compression field.
        compression: String,
    },
    /// The bag has no index (index_pos 0 or past the end).
    #[error(
        "{path}: the bag has no index (index_pos {index_pos}); was the recording interrupted? `rosbag reindex` repairs it"
    )]
    Unindexed {
        /// The path.
        path: PathBuf,
        /// The header's index_pos.
        index_pos: u64,
    },
    /// A record is malformed, or the container reader failed.
    #[error("{path}: {reason}")]
    Container {
        /// The path.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// An I/O error.
    #[error("{path}: {cause}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        cause: std::io::Error,
    },
}

/// One connection (topic and type) of a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Connection {
    /// Connection id.
    pub id: u32,
    /// Topic.
    pub topic: String,
    /// Message type (`sensor_msgs/PointCloud2`, …).
    pub msg_type: String,
    /// md5sum of the type's definition, hex.
    pub md5sum: String,
}

/// A message of a bag, its payload borrowed from the (decompressed) chunk.
#[derive(Debug, Clone, Copy)]
pub struct Message<'a> {
    /// Connection id.
    pub conn: u32,
    /// Time the recorder received it, ns.
    pub time_ns: u64,
    /// The serialized message.
    pub data: &'a [u8],
}

/// A message of a bag with its own copy of the payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OwnedMessage {
    /// Connection id.
    pub conn: u32,
    /// Time the recorder received it, ns.
    pub time_ns: u64,
    /// The serialized message.
    pub data: Vec<u8>,
}

/// An open bag.
pub struct Bag {
    path: PathBuf,
    inner: rosbag::RosBag,
    connections: Vec<Connection>,
    counts: BTreeMap<u32, u64>,
}

impl std::fmt::Debug for Bag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bag").field("path", &self.path).field("connections", &self.connections).finish_non_exhaustive()
    }
}

/// `1 message`, `3 messages`.
pub fn messages(n: u64) -> String {
    if n == 1 { "1 message".into() } else { format!("{n} messages") }
}

/// The `name=value` fields of a record header.
pub fn header_fields(mut header: &[u8]) -> Result<Vec<(&str, &[u8])>, String> {
    let mut out = Vec::new();
    while !header.is_empty() {
        let Some((len, rest)) = header.split_first_chunk::<4>() else {
            return Err(format!("header field length cut after {} bytes", header.len()));
        };
        let len = u32::from_le_bytes(*len) as usize;
        if len > rest.len() {
            return Err(format!("header field of {len} bytes with {} left", rest.len()));
        }
        let (field, rest) = rest.split_at(len);
        let eq = field.iter().position(|&b| b == b'=').ok_or("header field without '='")?;
        let name = std::str::from_utf8(&field[..eq]).map_err(|_| "header field name is not UTF-8")?;
        out.push((name, &field[eq + 1..]));
        header = rest;
    }
    Ok(out)
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> BagError + '_ {
    move |cause| BagError::Io { path: path.to_path_buf(), cause }
}

/// Walks the top-level records: checks the version, the index position and each chunk's
/// compression.
fn check_records(path: &Path) -> Result<(), BagError> {
    let mut file = std::fs::File::open(path).map_err(io(path))?;
    let len = file.metadata().map_err(io(path))?.len();
    let mut start = [0u8; 13];
    let got = file.read(&mut start).map_err(io(path))?;
    let start = &start[..got];
    if !start.starts_with(MAGIC) {
        return Err(BagError::NotABag { path: path.into(), start: String::from_utf8_lossy(start).into_owned() });
    }
    if start != VERSION {
        let version = String::from_utf8_lossy(&start[MAGIC.len()..]).trim().to_string();
        return Err(BagError::Version { path: path.into(), version });
    }
    let bad = |reason: String| BagError::Container { path: path.into(), reason };
    let mut file = std::io::BufReader::new(file);
    let mut pos = VERSION.len() as u64;
    let u32_at = |file: &mut std::io::BufReader<std::fs::File>, what: &str, at: u64| -> Result<u32, BagError> {
        let mut b = [0u8; 4];
        file.read_exact(&mut b)
            .map_err(|_| bad(format!("record at offset {at}: {what} cut by the end of the file")))?;
        Ok(u32::from_le_bytes(b))
    };
    let mut first = true;
    while pos < len {
        let header_len = u64::from(u32_at(&mut file, "header length", pos)?);
        if pos + 8 + header_len > len {
            return Err(bad(format!("record at offset {pos}: header of {header_len} bytes runs past the end")));
        }
        let mut header = vec![0u8; header_len as usize];
        file.read_exact(&mut header).map_err(io(path))?;
        let fields = header_fields(&header).map_err(|e| bad(format!("record at offset {pos}: {e}")))?;
        let field = |name: &str| fields.iter().find(|(n, _)| *n == name).map(|(_, v)| *v);
        let op = field("op").and_then(|v| v.first().copied());
        if first {
            if op != Some(OP_BAG_HEADER) {
                return Err(bad("the first record is not the bag header".into()));
            }
            let index_pos = field("index_pos")
                .and_then(|v| <[u8; 8]>::try_from(v).ok())
                .map(u64::from_le_bytes)
                .ok_or_else(|| bad("the bag header has no index_pos".into()))?;
            if index_pos == 0 || index_pos >= len {
                return Err(BagError::Unindexed { path: path.into(), index_pos });
            }
            first = false;
        }
        if op == Some(OP_CHUNK) {
            let compression = field("compression").unwrap_or(b"");
            if !COMPRESSIONS.iter().any(|c| c.as_bytes() == compression) {
                return Err(BagError::UnknownCompression {
                    path: path.into(),
                    offset: pos,
                    compression: String::from_utf8_lossy(compression).into_owned(),
                });
            }
        }
        let data_len = u64::from(u32_at(&mut file, "data length", pos)?);
        let next = pos + 8 + header_len + data_len;
        if next > len {
            return Err(bad(format!("record at offset {pos}: data of {data_len} bytes runs past the end")));
        }
        file.seek(SeekFrom::Start(next)).map_err(io(path))?;
        pos = next;
    }
    if first {
        return Err(bad("no bag header record".into()));
    }
    Ok(())
}

impl Bag {
    /// Opens a bag and reads its connections and message counts from its index.
    pub fn open(path: &Path) -> Result<Bag, BagError> {
        if !path.is_file() {
            return Err(BagError::NotFound { path: path.into() });
        }
        check_records(path)?;
        let container = |e: rosbag::Error| BagError::Container { path: path.into(), reason: e.to_string() };
        let inner =
            rosbag::RosBag::new(path).map_err(|e| BagError::Container { path: path.into(), reason: e.to_string() })?;
        let mut connections = Vec::new();
        let mut counts = BTreeMap::new();
        for record in inner.index_records() {
            match record.map_err(container)? {
                rosbag::IndexRecord::Connection(c) => {
                    let md5sum = c.md5sum.iter().map(|b| format!("{b:02x}")).collect();
                    connections.push(Connection { id: c.id, topic: c.topic.into(), msg_type: c.tp.into(), md5sum });
                }
                rosbag::IndexRecord::ChunkInfo(info) => {
                    for e in info.entries() {
                        *counts.entry(e.conn_id).or_insert(0) += u64::from(e.count);
                    }
                }
                rosbag::IndexRecord::IndexData(_) => {}
            }
        }
        connections.sort_by_key(|c| c.id);
        connections.dedup_by_key(|c| c.id);
        Ok(Bag { path: path.into(), inner, connections, counts })
    }

    /// The bag's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Its connections, by id.
    pub fn connections(&self) -> &[Connection] {
        &self.connections
    }

    /// The connections on `topic`.
    pub fn topic(&self, topic: &str) -> Vec<&Connection> {
        self.connections.iter().filter(|c| c.topic == topic).collect()
    }

    /// Messages on a connection, from the index.
    pub fn message_count(&self, conn: u32) -> u64 {
        self.counts.get(&conn).copied().unwrap_or(0)
    }

    /// The topics with their types and message counts, one `topic (type, n messages)` per
    /// topic, in name order, comma-separated.
    pub fn topics_summary(&self) -> String {
        let mut by_topic: BTreeMap<&str, (Vec<&str>, u64)> = BTreeMap::new();
        for c in &self.connections {
            let e = by_topic.entry(&c.topic).or_default();
            if !e.0.contains(&c.msg_type.as_str()) {
                e.0.push(&c.msg_type);
            }
            e.1 += self.message_count(c.id);
        }
        if by_topic.is_empty() {
            return "none".into();
        }
        by_topic
            .iter()
            .map(|(t, (types, n))| format!("{t} ({}, {})", types.join(" | "), messages(*n)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The first message of the connections in `wanted`, in file order: its connection,
    /// receive time (ns) and payload.
    pub fn first_message(&self, wanted: &[u32]) -> Result<Option<OwnedMessage>, BagError> {
        let container = |e: rosbag::Error| BagError::Container { path: self.path.clone(), reason: e.to_string() };
        for record in self.inner.chunk_records() {
            let rosbag::ChunkRecord::Chunk(chunk) = record.map_err(container)? else { continue };
            for m in chunk.messages() {
                if let rosbag::MessageRecord::MessageData(m) = m.map_err(container)?
                    && wanted.contains(&m.conn_id)
                {
                    return Ok(Some(OwnedMessage { conn: m.conn_id, time_ns: m.time, data: m.data.to_vec() }));
                }
            }
        }
        Ok(None)
    }

    /// Calls `f` with every message of the connections in `wanted`, in file order.
    pub fn for_each_message<E: From<BagError>>(
        &self,
        wanted: &[u32],
        mut f: impl FnMut(Message<'_>) -> Result<(), E>,
    ) -> Result<(), E> {
        let container = |e: rosbag::Error| BagError::Container { path: self.path.clone(), reason: e.to_string() };
        for record in self.inner.chunk_records() {
            let rosbag::ChunkRecord::Chunk(chunk) = record.map_err(container)? else { continue };
            for m in chunk.messages() {
                if let rosbag::MessageRecord::MessageData(m) = m.map_err(container)?
                    && wanted.contains(&m.conn_id)
                {
                    f(Message { conn: m.conn_id, time_ns: m.time, data: m.data })?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(out: &mut Vec<u8>, text: &[u8]) {
        out.extend_from_slice(&(text.len() as u32).to_le_bytes());
        out.extend_from_slice(text);
    }

    #[test]
    fn header_fields_split_on_the_first_equals() {
        let mut h = Vec::new();
        field(&mut h, b"op=\x05");
        field(&mut h, b"compression=lz4");
        field(&mut h, b"md5=a=b");
        let f = header_fields(&h).unwrap();
        assert_eq!(f, vec![("op", &b"\x05"[..]), ("compression", &b"lz4"[..]), ("md5", &b"a=b"[..])]);
        assert!(header_fields(&h[..h.len() - 1]).is_err());
        assert!(header_fields(&[3, 0, 0, 0, b'a', b'b', b'c']).unwrap_err().contains("'='"));
    }

    fn record(out: &mut Vec<u8>, fields: &[&[u8]], data: &[u8]) {
        let mut h = Vec::new();
        for f in fields {
            field(&mut h, f);
        }
        out.extend_from_slice(&(h.len() as u32).to_le_bytes());
        out.extend_from_slice(&h);
        out.extend_from_slice(&(data.len() as u32).to_le_bytes());
        out.extend_from_slice(data);
    }

    fn bag_bytes(index_pos: u64, compression: &[u8]) -> Vec<u8> {
        let mut b = VERSION.to_vec();
        let mut header = b"index_pos=".to_vec();
        header.extend_from_slice(&index_pos.to_le_bytes());
        record(&mut b, &[b"op=\x03", &header, b"conn_count=\0\0\0\0", b"chunk_count=\0\0\0\0"], b"    ");
        let mut c = b"compression=".to_vec();
        c.extend_from_slice(compression);
        record(&mut b, &[b"op=\x05", &c, b"size=\0\0\0\0"], b"");
        b
    }

    #[test]
    fn record_walk_names_version_index_and_compression() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, bytes: &[u8]| {
            let p = dir.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            p
        };
        let ok = write("ok.bag", &bag_bytes(70, b"lz4"));
        check_records(&ok).unwrap();
        let p = write("zstd.bag", &bag_bytes(70, b"zstd"));
        let e = check_records(&p).unwrap_err();
        assert!(
            matches!(&e, BagError::UnknownCompression { offset: 94, compression, .. } if compression == "zstd"),
            "{e}"
        );
        let p = write("noindex.bag", &bag_bytes(0, b"none"));
        assert!(matches!(check_records(&p).unwrap_err(), BagError::Unindexed { index_pos: 0, .. }));
        let p = write("old.bag", b"#ROSBAG V1.2\nabcdef");
        let e = check_records(&p).unwrap_err();
        assert!(e.to_string().contains("format 1.2"), "{e}");
        let p = write("text.bag", b"hello");
        assert!(matches!(check_records(&p).unwrap_err(), BagError::NotABag { .. }));
        let mut cut = bag_bytes(70, b"none");
        cut.truncate(cut.len() - 3);
        let p = write("cut.bag", &cut);
        assert!(check_records(&p).unwrap_err().to_string().contains("runs past the end"));
        assert!(matches!(Bag::open(&dir.path().join("absent.bag")).unwrap_err(), BagError::NotFound { .. }));
    }
}
