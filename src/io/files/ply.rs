//! PLY files (Stanford polygon format): the vertex positions as a point cloud.
//!
//! Takes a PLY file (ascii, binary_little_endian or binary_big_endian, format 1.0) and gives the finite
//! `x y z` of its `vertex` element as a [`PointCloud`], with the number of non-finite vertices dropped.
//! Other vertex properties, list properties and other elements (faces, edges, ...) are walked over and
//! skipped. Every count the header claims is checked against the bytes present before allocating.

use std::fmt;
use std::path::Path;

use crate::cloud::PointCloud;
use crate::io::ReadError;

/// How a PLY file stores its elements (the `format` line).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyFormat {
    Ascii,
    BinaryLittleEndian,
    BinaryBigEndian,
}

impl fmt::Display for PlyFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Ascii => "ascii",
            Self::BinaryLittleEndian => "binary_little_endian",
            Self::BinaryBigEndian => "binary_big_endian",
        })
    }
}

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Self::F32 | Self::F64)
    }

    /// The value at the start of `b` (at least [`Self::size`] bytes long).
    fn read(self, b: &[u8], big_endian: bool) -> f64 {
        let mut a = [0u8; 8];
        let n = self.size();
        a[..n].copy_from_slice(&b[..n]);
        if big_endian {
            a[..n].reverse();
        }
        let a4 = [a[0], a[1], a[2], a[3]];
        match self {
            Self::I8 => f64::from(a[0] as i8),
            Self::U8 => f64::from(a[0]),
            Self::I16 => f64::from(i16::from_le_bytes([a[0], a[1]])),
            Self::U16 => f64::from(u16::from_le_bytes([a[0], a[1]])),
            Self::I32 => f64::from(i32::from_le_bytes(a4)),
            Self::U32 => f64::from(u32::from_le_bytes(a4)),
            Self::F32 => f64::from(f32::from_le_bytes(a4)),
            Self::F64 => f64::from_le_bytes(a),
        }
    }
}

/// One property of an element: a scalar, or a list (count type, item type).
#[derive(Debug, Clone, PartialEq, Eq)]
struct Property {
    name: String,
    kind: Kind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone, PartialEq, Eq)]
struct Element {
    name: String,
    count: u64,
    properties: Vec<Property>,
}

impl Element {
    /// The size of one item when no property is a list.
    fn fixed_size(&self) -> Option<usize> {
        self.properties
            .iter()
            .map(|p| match p.kind {
                Kind::Scalar(s) => Some(s.size()),
                Kind::List { .. } => None,
            })
            .sum()
    }

    /// The fewest bytes one item can take in binary (a list may be empty).
    fn min_size(&self) -> usize {
        self.properties
            .iter()
            .map(|p| match p.kind {
                Kind::Scalar(s) | Kind::List { count: s, .. } => s.size(),
            })
            .sum()
    }
}

/// A PLY file's vertices read into memory.
#[derive(Debug, Clone, PartialEq)]
pub struct PlyCloud {
    /// The finite vertex positions, unorganized and unlabelled.
    pub cloud: PointCloud,
    /// Vertices dropped because x, y or z was not finite.
    pub dropped_non_finite: usize,
    pub format: PlyFormat,
    /// The vertex element's properties as `x float`, `red uchar`, `list uchar int vertex_indices`.
    pub vertex_properties: Vec<String>,
    /// Every element as (name, count), in file order.
    pub elements: Vec<(String, u64)>,
}

/// Reads the PLY file at `path`.
pub fn read_ply_file(path: &Path) -> Result<PlyCloud, ReadError> {
    let bytes = std::fs::read(path).map_err(|e| ReadError::io(path, e))?;
    read_ply_bytes(&bytes, path)
}

/// Reads a PLY file from its bytes; `path` names it in errors.
///
/// ```
/// let text = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n4 5 nan\n";
/// let ply = startrack::internals::io::ply::read_ply_bytes(text, "a.ply".as_ref()).unwrap();
/// assert_eq!(ply.cloud.points, vec![[1.0, 2.0, 3.0]]);
/// assert_eq!(ply.dropped_non_finite, 1);
/// ```
pub fn read_ply_bytes(bytes: &[u8], path: &Path) -> Result<PlyCloud, ReadError> {
    let (format, elements, data_offset) = read_header(bytes, path)?;
    let vertex = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| ReadError::malformed(path, "header", "no `element vertex`"))?;
    let mut xyz = [0usize; 3];
    for (slot, axis) in xyz.iter_mut().zip(["x", "y", "z"]) {
        let found = elements[vertex]
            .properties
            .iter()
            .position(|p| p.name == axis)
            .ok_or_else(|| {
                ReadError::malformed(path, "header", format!("vertex property {axis} missing"))
            })?;
        if matches!(elements[vertex].properties[found].kind, Kind::List { .. }) {
            return Err(ReadError::malformed(
                path,
                "header",
                format!("vertex property {axis} is a list, expected a scalar"),
            ));
        }
        *slot = found;
    }
    let mut reader = Reader {
        path,
        data: &bytes[data_offset..],
        data_offset,
        pos: 0,
        format,
        cloud: PointCloud::default(),
        dropped_non_finite: 0,
    };
    match format {
        PlyFormat::Ascii => reader.walk_ascii(&elements, vertex, xyz)?,
        PlyFormat::BinaryLittleEndian | PlyFormat::BinaryBigEndian => {
            reader.walk_binary(&elements, vertex, xyz)?
        }
    }
    let vertex_properties = elements[vertex]
        .properties
        .iter()
        .map(|p| match p.kind {
            Kind::Scalar(s) => format!("{} {}", p.name, scalar_name(s)),
            Kind::List { count, item } => format!(
                "list {} {} {}",
                scalar_name(count),
                scalar_name(item),
                p.name
            ),
        })
        .collect();
    Ok(PlyCloud {
        cloud: reader.cloud,
        dropped_non_finite: reader.dropped_non_finite,
        format,
        vertex_properties,
        elements: elements.into_iter().map(|e| (e.name, e.count)).collect(),
    })
}

fn scalar_name(s: Scalar) -> &'static str {
    match s {
        Scalar::I8 => "char",
        Scalar::U8 => "uchar",
        Scalar::I16 => "short",
        Scalar::U16 => "ushort",
        Scalar::I32 => "int",
        Scalar::U32 => "uint",
        Scalar::F32 => "float",
        Scalar::F64 => "double",
    }
}

/// Parses the header: the format, the elements, and where the data starts.
fn read_header(bytes: &[u8], path: &Path) -> Result<(PlyFormat, Vec<Element>, usize), ReadError> {
    let mut pos = 0;
    let mut line_no = 0;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        if pos >= bytes.len() {
            return Err(ReadError::malformed(
                path,
                format!("byte {pos}"),
                "header ends without `end_header`",
            ));
        }
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |k| pos + k);
        line_no += 1;
        let at = format!("header line {line_no}");
        let bad = |what: String| ReadError::malformed(path, at.clone(), what);
        let line = std::str::from_utf8(&bytes[pos..end])
            .map_err(|_| bad("not text (is `end_header` missing?)".into()))?
            .trim();
        pos = (end + 1).min(bytes.len());
        if line_no == 1 {
            if line != "ply" {
                return Err(bad(
                    "not a PLY file (expected `ply` on the first line)".into()
                ));
            }
            continue;
        }
        let words: Vec<&str> = line.split_ascii_whitespace().collect();
        match words.as_slice() {
            [] | ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, version] => {
                if *version != "1.0" {
                    return Err(ReadError::Unsupported {
                        path: path.to_path_buf(),
                        what: format!("PLY format version {version} (this reader knows 1.0)"),
                    });
                }
                format = Some(match *f {
                    "ascii" => PlyFormat::Ascii,
                    "binary_little_endian" => PlyFormat::BinaryLittleEndian,
                    "binary_big_endian" => PlyFormat::BinaryBigEndian,
                    other => return Err(bad(format!("unknown format `{other}`"))),
                });
            }
            ["element", name, count] => {
                let count = count
                    .parse()
                    .map_err(|_| bad(format!("element count `{count}` is not an integer")))?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                });
            }
            ["property", rest @ ..] => {
                let element = elements
                    .last_mut()
                    .ok_or_else(|| bad("property before any element".into()))?;
                let scalar = |t: &str| {
                    Scalar::parse(t).ok_or_else(|| bad(format!("unknown property type `{t}`")))
                };
                let (name, kind) = match rest {
                    ["list", count, item, name] => {
                        let count = scalar(count)?;
                        if !count.is_integer() {
                            return Err(bad("list count type must be an integer".into()));
                        }
                        (
                            name,
                            Kind::List {
                                count,
                                item: scalar(item)?,
                            },
                        )
                    }
                    [ty, name] => (name, Kind::Scalar(scalar(ty)?)),
                    _ => return Err(bad(format!("malformed property line `{line}`"))),
                };
                element.properties.push(Property {
                    name: name.to_string(),
                    kind,
                });
            }
            ["end_header"] => break,
            _ => return Err(bad(format!("unknown header line `{line}`"))),
        }
    }
    let format = format.ok_or_else(|| ReadError::malformed(path, "header", "no `format` line"))?;
    Ok((format, elements, pos))
}

/// Walks the data section, keeping the vertex positions.
struct Reader<'a> {
    path: &'a Path,
    data: &'a [u8],
    data_offset: usize,
    pos: usize,
    format: PlyFormat,
    cloud: PointCloud,
    dropped_non_finite: usize,
}

impl Reader<'_> {
    fn push(&mut self, p: [f64; 3]) {
        if p.iter().all(|v| v.is_finite()) {
            self.cloud.points.push(p.map(|v| v as f32));
        } else {
            self.dropped_non_finite += 1;
        }
    }

    fn truncated(&self, element: &Element, item: u64) -> ReadError {
        ReadError::malformed(
            self.path,
            format!("byte {}", self.data_offset + self.pos),
            format!(
                "data truncated in element {} item {item} of {}",
                element.name, element.count
            ),
        )
    }

    fn walk_binary(
        &mut self,
        elements: &[Element],
        vertex: usize,
        xyz: [usize; 3],
    ) -> Result<(), ReadError> {
        let big_endian = self.format == PlyFormat::BinaryBigEndian;
        for (k, element) in elements.iter().enumerate() {
            if element.properties.is_empty() {
                continue;
            }
            let remaining = self.data.len() - self.pos;
            // Every item takes at least min_size > 0 bytes: a count the file cannot hold is an error
            // before anything is allocated.
            let min_bytes = usize::try_from(element.count)
                .ok()
                .and_then(|c| c.checked_mul(element.min_size()));
            if min_bytes.is_none_or(|b| b > remaining) {
                return Err(ReadError::malformed(
                    self.path,
                    format!("byte {}", self.data_offset + self.pos),
                    format!(
                        "element {} claims {} items of at least {} bytes, {remaining} bytes left",
                        element.name,
                        element.count,
                        element.min_size()
                    ),
                ));
            }
            let count = element.count as usize;
            if k == vertex {
                self.cloud.points.reserve_exact(count);
            }
            if let Some(size) = element.fixed_size() {
                // Fixed-size items: the check above covers all of them.
                if k == vertex {
                    let offsets = xyz.map(|j| offset_of(element, j));
                    let types = xyz.map(|j| match element.properties[j].kind {
                        Kind::Scalar(s) => s,
                        Kind::List { item, .. } => item,
                    });
                    for item in self.data[self.pos..self.pos + count * size].chunks_exact(size) {
                        let p = [0, 1, 2].map(|a| types[a].read(&item[offsets[a]..], big_endian));
                        self.push(p);
                    }
                }
                self.pos += count * size;
                continue;
            }
            for item in 0..element.count {
                let mut p = [0.0; 3];
                for (j, property) in element.properties.iter().enumerate() {
                    match property.kind {
                        Kind::Scalar(s) => {
                            let b = self
                                .data
                                .get(self.pos..self.pos + s.size())
                                .ok_or_else(|| self.truncated(element, item))?;
                            if let Some(a) = xyz.iter().position(|&x| x == j) {
                                p[a] = s.read(b, big_endian);
                            }
                            self.pos += s.size();
                        }
                        Kind::List { count, item: ty } => {
                            let b = self
                                .data
                                .get(self.pos..self.pos + count.size())
                                .ok_or_else(|| self.truncated(element, item))?;
                            let n = count.read(b, big_endian);
                            if n < 0.0 {
                                return Err(ReadError::malformed(
                                    self.path,
                                    format!("byte {}", self.data_offset + self.pos),
                                    format!("negative list length {n}"),
                                ));
                            }
                            self.pos += count.size();
                            let len = n as usize * ty.size();
                            if len > self.data.len() - self.pos {
                                return Err(self.truncated(element, item));
                            }
                            self.pos += len;
                        }
                    }
                }
                if k == vertex {
                    self.push(p);
                }
            }
        }
        Ok(())
    }

    fn walk_ascii(
        &mut self,
        elements: &[Element],
        vertex: usize,
        xyz: [usize; 3],
    ) -> Result<(), ReadError> {
        let (path, data) = (self.path, self.data);
        let text = std::str::from_utf8(data).map_err(|e| {
            ReadError::malformed(
                path,
                format!("byte {}", self.data_offset + e.valid_up_to()),
                "ascii data is not text",
            )
        })?;
        let mut tokens = text.split_ascii_whitespace();
        for (k, element) in elements.iter().enumerate() {
            if element.properties.is_empty() {
                continue;
            }
            let bad = |item: u64, what: String| {
                ReadError::malformed(path, format!("element {} item {item}", element.name), what)
            };
            if k == vertex {
                // Each value takes at least two bytes: bounds the allocation by the file's size.
                let most = data.len() / (2 * element.properties.len()) + 1;
                self.cloud
                    .points
                    .reserve_exact((element.count as usize).min(most));
            }
            for item in 0..element.count {
                let mut p = [0.0; 3];
                for (j, property) in element.properties.iter().enumerate() {
                    let mut next = || {
                        tokens.next().ok_or_else(|| {
                            bad(
                                item,
                                format!("ascii data ends (element has {} items)", element.count),
                            )
                        })
                    };
                    match property.kind {
                        Kind::Scalar(_) => {
                            let word = next()?;
                            if let Some(a) = xyz.iter().position(|&x| x == j) {
                                p[a] = word.parse().map_err(|_| {
                                    bad(item, format!("value `{word}` is not a number"))
                                })?;
                            }
                        }
                        Kind::List { .. } => {
                            let word = next()?;
                            let n: usize = word.parse().map_err(|_| {
                                bad(item, format!("list length `{word}` is not an integer"))
                            })?;
                            for _ in 0..n {
                                next()?;
                            }
                        }
                    }
                }
                if k == vertex {
                    self.push(p);
                }
            }
        }
        Ok(())
    }
}

/// The byte offset of property `j` in a fixed-size item.
fn offset_of(element: &Element, j: usize) -> usize {
    element.properties[..j]
        .iter()
        .map(|p| match p.kind {
            Kind::Scalar(s) | Kind::List { count: s, .. } => s.size(),
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path() -> &'static Path {
        Path::new("t.ply")
    }

    fn error_text(bytes: &[u8]) -> String {
        match read_ply_bytes(bytes, path()) {
            Ok(ply) => panic!("expected an error, read {} points", ply.cloud.len()),
            Err(e) => e.to_string(),
        }
    }

    const ASCII: &str = "ply\nformat ascii 1.0\ncomment made by hand\nelement edge 2\nproperty list uchar int pair\nproperty uchar red\nelement vertex 3\nproperty float32 x\nproperty uchar red\nproperty list uchar float hist\nproperty float y\nproperty double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n2 0 1 255\n3 1 2 4 7\n1 9 2 0.5 0.25 2 2\n-1 0 0 4 5e-1\n0 0 1 7 nan 0\n3 0 1 2\n";

    #[test]
    fn ascii_skips_other_properties_lists_and_elements() {
        let ply = read_ply_bytes(ASCII.as_bytes(), path()).unwrap();
        assert_eq!(ply.cloud.points, vec![[1.0, 2.0, 2.0], [-1.0, 4.0, 0.5]]);
        assert_eq!(ply.dropped_non_finite, 1);
        assert_eq!(ply.format, PlyFormat::Ascii);
        assert_eq!(
            ply.elements,
            vec![("edge".into(), 2), ("vertex".into(), 3), ("face".into(), 1)]
        );
        assert_eq!(ply.vertex_properties[2], "list uchar float hist");
    }

    /// The same cloud in binary: an edge element with lists before, a face after.
    fn binary(big_endian: bool) -> Vec<u8> {
        let format = if big_endian {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        };
        let mut b = format!("ply\nformat {format} 1.0\nelement edge 1\nproperty list uchar int pair\nelement vertex 2\nproperty double x\nproperty short s\nproperty double y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n").into_bytes();
        let e8 = |v: f64| {
            if big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let e4 = |v: f32| {
            if big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let i4 = |v: i32| {
            if big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        b.push(2);
        b.extend(i4(0));
        b.extend(i4(1));
        for (x, y, z) in [(1.5, -2.0, 3.0f32), (0.25, 8.0, -1.0)] {
            b.extend(e8(x));
            b.extend([0x12, 0x34]);
            b.extend(e8(y));
            b.extend(e4(z));
        }
        b.push(3);
        for i in 0..3 {
            b.extend(i4(i));
        }
        b
    }

    #[test]
    fn binary_both_endians() {
        for big_endian in [false, true] {
            let ply = read_ply_bytes(&binary(big_endian), path()).unwrap();
            assert_eq!(ply.cloud.points, vec![[1.5, -2.0, 3.0], [0.25, 8.0, -1.0]]);
        }
    }

    #[test]
    fn truncated_binary_is_an_error_at_every_length() {
        let full = binary(false);
        let header_len = full.len() - (1 + 8 + 2 * 22 + 1 + 12);
        for len in 0..full.len() {
            let e = error_text(&full[..len]);
            assert!(e.starts_with("t.ply: "), "{e}");
            if len > header_len {
                assert!(
                    e.contains("truncated") || e.contains("claims"),
                    "{len}: {e}"
                );
            }
        }
    }

    #[test]
    fn empty_and_one_vertex() {
        let head = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
        assert!(
            read_ply_bytes(head.as_bytes(), path())
                .unwrap()
                .cloud
                .is_empty()
        );
        let one = head.replace("vertex 0", "vertex 1") + "1 2 3\n";
        let ply = read_ply_bytes(one.as_bytes(), path()).unwrap();
        assert_eq!(ply.cloud.points, vec![[1.0, 2.0, 3.0]]);
    }

    #[test]
    fn bad_files_are_errors_that_say_what() {
        let cases = [
            (ASCII.replace("ply\n", "plx\n"), "not a PLY file"),
            (ASCII.replace("format ascii 1.0\n", ""), "no `format` line"),
            (
                ASCII.replace("ascii 1.0", "ascii 2.0"),
                "format version 2.0",
            ),
            (
                ASCII.replace("float y", "float w"),
                "vertex property y missing",
            ),
            (
                ASCII.replace("float y", "quad y"),
                "unknown property type `quad`",
            ),
            (
                ASCII.replace("element vertex", "element point"),
                "no `element vertex`",
            ),
            (ASCII.replace("end_header\n", ""), "unknown header line"),
            (ASCII.replace("face 1", "face 2"), "ascii data ends"),
            (ASCII.replace("-1 0 0 4", "-1 0 0 x"), "`x` is not a number"),
            (ASCII.replace("2 0 1 255", "-2 0 1 255"), "list length `-2`"),
        ];
        for (text, expected) in cases {
            let e = error_text(text.as_bytes());
            assert!(e.contains(expected), "`{e}` lacks `{expected}`");
        }
        let mut b = binary(false);
        let at = b.windows(8).position(|w| w == b"vertex 2").unwrap();
        b.splice(at..at + 8, b"vertex 1000000000000".iter().copied());
        let e = error_text(&b);
        assert!(e.contains("claims 1000000000000 items"), "{e}");
    }
}
