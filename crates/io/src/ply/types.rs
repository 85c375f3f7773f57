//! Header-level types: formats, scalar types, element and property definitions.

use std::fmt;

/// How the data after the header is encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PlyFormat {
    /// `format ascii 1.0`: one text line per row.
    Ascii,
    /// `format binary_little_endian 1.0`.
    BinaryLittleEndian,
    /// `format binary_big_endian 1.0`.
    BinaryBigEndian,
}

impl PlyFormat {
    /// All formats.
    pub const ALL: [PlyFormat; 3] = [PlyFormat::Ascii, PlyFormat::BinaryLittleEndian, PlyFormat::BinaryBigEndian];

    /// The name used on the `format` line.
    pub fn name(self) -> &'static str {
        match self {
            PlyFormat::Ascii => "ascii",
            PlyFormat::BinaryLittleEndian => "binary_little_endian",
            PlyFormat::BinaryBigEndian => "binary_big_endian",
        }
    }

    /// The format named `name` on a `format` line.
    pub fn from_name(name: &str) -> Option<PlyFormat> {
        PlyFormat::ALL.into_iter().find(|f| f.name() == name)
    }
}

/// A PLY scalar type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ScalarType {
    /// `char` / `int8`.
    I8,
    /// `uchar` / `uint8`.
    U8,
    /// `short` / `int16`.
    I16,
    /// `ushort` / `uint16`.
    U16,
    /// `int` / `int32`.
    I32,
    /// `uint` / `uint32`.
    U32,
    /// `float` / `float32`.
    F32,
    /// `double` / `float64`.
    F64,
}

impl ScalarType {
    /// All scalar types.
    pub const ALL: [ScalarType; 8] = [
        ScalarType::I8,
        ScalarType::U8,
        ScalarType::I16,
        ScalarType::U16,
        ScalarType::I32,
        ScalarType::U32,
        ScalarType::F32,
        ScalarType::F64,
    ];

    /// Size of one value in binary files, bytes.
    pub fn size(self) -> usize {
        match self {
            ScalarType::I8 | ScalarType::U8 => 1,
            ScalarType::I16 | ScalarType::U16 => 2,
            ScalarType::I32 | ScalarType::U32 | ScalarType::F32 => 4,
            ScalarType::F64 => 8,
        }
    }

    /// True for `float` and `double`.
    pub fn is_float(self) -> bool {
        matches!(self, ScalarType::F32 | ScalarType::F64)
    }

    /// The classic name written by our writer (`char`, `uchar`, …, `float`, `double`).
    pub fn name(self) -> &'static str {
        match self {
            ScalarType::I8 => "char",
            ScalarType::U8 => "uchar",
            ScalarType::I16 => "short",
            ScalarType::U16 => "ushort",
            ScalarType::I32 => "int",
            ScalarType::U32 => "uint",
            ScalarType::F32 => "float",
            ScalarType::F64 => "double",
        }
    }

    /// The type of a name, classic or sized alias (`int8`, `uint8`, …, `float32`, `float64`).
    pub fn from_name(name: &str) -> Option<ScalarType> {
        Some(match name {
            "char" | "int8" => ScalarType::I8,
            "uchar" | "uint8" => ScalarType::U8,
            "short" | "int16" => ScalarType::I16,
            "ushort" | "uint16" => ScalarType::U16,
            "int" | "int32" => ScalarType::I32,
            "uint" | "uint32" => ScalarType::U32,
            "float" | "float32" => ScalarType::F32,
            "double" | "float64" => ScalarType::F64,
            _ => return None,
        })
    }
}

impl fmt::Display for ScalarType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The type of a property: one scalar per row, or a variable-length list.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PropertyKind {
    /// `property <type> <name>`.
    Scalar(ScalarType),
    /// `property list <count> <item> <name>`; `count` is an integer type.
    List {
        /// Type of the length prefix.
        count: ScalarType,
        /// Type of the items.
        item: ScalarType,
    },
}

/// One `property` line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PropertyDef {
    /// The property name.
    pub name: String,
    /// Its type.
    pub kind: PropertyKind,
}

/// One `element` line and its properties.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ElementDef {
    /// The element name (`vertex`, `face`, `trajectory`, …).
    pub name: String,
    /// Number of rows declared.
    pub count: u64,
    /// Properties in file order.
    pub properties: Vec<PropertyDef>,
}

impl ElementDef {
    /// The property called `name`.
    pub fn property(&self, name: &str) -> Option<&PropertyDef> {
        self.properties.iter().find(|p| p.name == name)
    }

    /// Property names in file order.
    pub fn property_names(&self) -> Vec<String> {
        self.properties.iter().map(|p| p.name.clone()).collect()
    }

    /// Bytes per row in binary files when no property is a list, else `None`.
    pub fn fixed_stride(&self) -> Option<usize> {
        self.properties
            .iter()
            .map(|p| match p.kind {
                PropertyKind::Scalar(t) => Some(t.size()),
                PropertyKind::List { .. } => None,
            })
            .sum()
    }
}

/// A parsed PLY header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlyHeader {
    /// How the data is encoded.
    pub format: PlyFormat,
    /// `comment` lines, text after `comment `, in order.
    pub comments: Vec<String>,
    /// `obj_info` lines, text after `obj_info `, in order.
    pub obj_info: Vec<String>,
    /// Elements in file order.
    pub elements: Vec<ElementDef>,
}

impl PlyHeader {
    /// The element called `name`.
    pub fn element(&self, name: &str) -> Option<&ElementDef> {
        self.elements.iter().find(|e| e.name == name)
    }

    /// Element names in file order.
    pub fn element_names(&self) -> Vec<String> {
        self.elements.iter().map(|e| e.name.clone()).collect()
    }
}
