//! The PCD header (PCD v0.5–v0.7): FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, VIEWPOINT, POINTS, DATA.
//!
//! Takes the bytes of a PCD file and gives a checked [`PcdHeader`]: every field a known type, x, y and
//! z present once, POINTS = WIDTH × HEIGHT, and where the data starts. v0.5/v0.6 files may lack SIZE
//! and TYPE (4-byte floats then) and WIDTH (POINTS then); COUNT defaults to 1.

use std::fmt;
use std::path::Path;

use crate::io::ReadError;

/// The scalar type of a PCD field: its TYPE letter and SIZE in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldType {
    I8,
    I16,
    I32,
    I64,
    U8,
    U16,
    U32,
    U64,
    F32,
    F64,
}

impl FieldType {
    /// The type for a TYPE letter (`I`, `U`, `F`) and SIZE; `None` for a combination PCD does not have.
    pub fn from_header(letter: &str, size: usize) -> Option<Self> {
        Some(match (letter, size) {
            ("I", 1) => Self::I8,
            ("I", 2) => Self::I16,
            ("I", 4) => Self::I32,
            ("I", 8) => Self::I64,
            ("U", 1) => Self::U8,
            ("U", 2) => Self::U16,
            ("U", 4) => Self::U32,
            ("U", 8) => Self::U64,
            ("F", 4) => Self::F32,
            ("F", 8) => Self::F64,
            _ => return None,
        })
    }

    /// The size of one value in bytes.
    pub fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::I64 | Self::U64 | Self::F64 => 8,
        }
    }

    /// The TYPE letter.
    pub fn letter(self) -> char {
        match self {
            Self::I8 | Self::I16 | Self::I32 | Self::I64 => 'I',
            Self::U8 | Self::U16 | Self::U32 | Self::U64 => 'U',
            Self::F32 | Self::F64 => 'F',
        }
    }

    /// The little-endian value at the start of `b` as f64. `b` holds at least [`Self::size`] bytes.
    pub(super) fn read_f64(self, b: &[u8]) -> f64 {
        match self {
            Self::I8 => f64::from(i8::from_le_bytes([b[0]])),
            Self::U8 => f64::from(b[0]),
            Self::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
            Self::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
            Self::I32 => f64::from(i32::from_le_bytes(bytes4(b))),
            Self::U32 => f64::from(u32::from_le_bytes(bytes4(b))),
            Self::F32 => f64::from(f32::from_le_bytes(bytes4(b))),
            Self::I64 => i64::from_le_bytes(bytes8(b)) as f64,
            Self::U64 => u64::from_le_bytes(bytes8(b)) as f64,
            Self::F64 => f64::from_le_bytes(bytes8(b)),
        }
    }
}

/// The first 4 bytes of `b` (one bounds check, one load).
#[inline]
pub(super) fn bytes4(b: &[u8]) -> [u8; 4] {
    let mut a = [0; 4];
    a.copy_from_slice(&b[..4]);
    a
}

#[inline]
fn bytes8(b: &[u8]) -> [u8; 8] {
    let mut a = [0; 8];
    a.copy_from_slice(&b[..8]);
    a
}

/// One field of a PCD header: name, type and COUNT (values per point).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PcdField {
    /// The name; `_` marks padding.
    pub name: String,
    pub ty: FieldType,
    pub count: usize,
}

impl fmt::Display for PcdField {
    /// `x F4`, or `fpfh F4x33` when COUNT > 1.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}{}", self.name, self.ty.letter(), self.ty.size())?;
        if self.count != 1 {
            write!(f, "x{}", self.count)?;
        }
        Ok(())
    }
}

/// How a PCD file stores its points (the DATA line).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PcdEncoding {
    Ascii,
    Binary,
    BinaryCompressed,
}

impl fmt::Display for PcdEncoding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Ascii => "ascii",
            Self::Binary => "binary",
            Self::BinaryCompressed => "binary_compressed",
        })
    }
}

/// A parsed PCD header.
#[derive(Debug, Clone, PartialEq)]
pub struct PcdHeader {
    /// The VERSION value as written (`.5`, `0.7`), or `0.7` when the line is absent.
    pub version: String,
    pub fields: Vec<PcdField>,
    pub width: u32,
    pub height: u32,
    /// WIDTH × HEIGHT.
    pub points: usize,
    pub encoding: PcdEncoding,
    /// Bytes per point: the sum of SIZE × COUNT.
    pub point_size: usize,
    /// Where the data starts: the byte after the DATA line.
    pub data_offset: usize,
    /// The number of header lines, DATA included (for line numbers in ascii data errors).
    pub header_lines: usize,
    /// The indices in `fields` of x, y and z.
    pub xyz: [usize; 3],
    /// The index in `fields` of `label`, when there is one.
    pub label: Option<usize>,
    /// The index in `fields` of `time` (seconds after the frame's stamp), when there is one.
    pub time: Option<usize>,
}

/// Parses the header of a PCD file from its bytes, checking the fields x, y and z are there.
pub fn read_header(bytes: &[u8], path: &Path) -> Result<PcdHeader, ReadError> {
    let mut raw = RawHeader::default();
    let mut pos = 0;
    let mut line_no = 0;
    let data_offset = loop {
        if pos >= bytes.len() {
            return Err(ReadError::malformed(
                path,
                format!("byte {pos}"),
                "header ends without a DATA line (expected `DATA ascii`, `DATA binary` or `DATA binary_compressed`)",
            ));
        }
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |k| pos + k);
        line_no += 1;
        let at = || format!("header line {line_no}");
        let line = std::str::from_utf8(&bytes[pos..end]).map_err(|_| {
            ReadError::malformed(path, at(), "not text (is the DATA line missing?)")
        })?;
        pos = (end + 1).min(bytes.len());
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut words = line.split_ascii_whitespace();
        let key = words.next().unwrap_or_default();
        let values: Vec<&str> = words.collect();
        if raw
            .set(key, &values)
            .map_err(|what| ReadError::malformed(path, at(), what))?
        {
            break pos;
        }
    };
    raw.finish(path, data_offset, line_no)
}

/// Header lines as found, before defaults and checks.
#[derive(Default)]
struct RawHeader {
    version: Option<String>,
    fields: Option<Vec<String>>,
    sizes: Option<Vec<String>>,
    types: Option<Vec<String>>,
    counts: Option<Vec<String>>,
    width: Option<u64>,
    height: Option<u64>,
    points: Option<u64>,
    viewpoint: bool,
    encoding: Option<PcdEncoding>,
}

impl RawHeader {
    /// Records one header line; true when it was the DATA line.
    fn set(&mut self, key: &str, values: &[&str]) -> Result<bool, String> {
        let owned = || values.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let one = || match values {
            [v] => Ok(*v),
            _ => Err(format!("{key} takes one value, found {}", values.len())),
        };
        let number = || {
            let v = one()?;
            v.parse::<u64>()
                .map_err(|_| format!("{key} `{v}` is not a non-negative integer"))
        };
        let duplicate = |seen: bool| {
            if seen {
                Err(format!("{key} given twice"))
            } else {
                Ok(())
            }
        };
        match key {
            "VERSION" => {
                duplicate(self.version.is_some())?;
                self.version = Some(one()?.to_string());
            }
            "FIELDS" | "COLUMNS" => {
                duplicate(self.fields.is_some())?;
                self.fields = Some(owned());
            }
            "SIZE" => {
                duplicate(self.sizes.is_some())?;
                self.sizes = Some(owned());
            }
            "TYPE" => {
                duplicate(self.types.is_some())?;
                self.types = Some(owned());
            }
            "COUNT" => {
                duplicate(self.counts.is_some())?;
                self.counts = Some(owned());
            }
            "WIDTH" => {
                duplicate(self.width.is_some())?;
                self.width = Some(number()?);
            }
            "HEIGHT" => {
                duplicate(self.height.is_some())?;
                self.height = Some(number()?);
            }
            "POINTS" => {
                duplicate(self.points.is_some())?;
                self.points = Some(number()?);
            }
            "VIEWPOINT" => {
                duplicate(self.viewpoint)?;
                if values.len() != 7 || values.iter().any(|v| v.parse::<f64>().is_err()) {
                    return Err("VIEWPOINT takes 7 numbers (tx ty tz qw qx qy qz)".into());
                }
                self.viewpoint = true;
            }
            "DATA" => {
                self.encoding = Some(match one()? {
                    "ascii" => PcdEncoding::Ascii,
                    "binary" => PcdEncoding::Binary,
                    "binary_compressed" => PcdEncoding::BinaryCompressed,
                    other => {
                        return Err(format!(
                            "unknown DATA `{other}` (expected ascii, binary or binary_compressed)"
                        ));
                    }
                });
                return Ok(true);
            }
            other => {
                return Err(format!(
                    "unknown header line `{other}` (is the DATA line missing?)"
                ));
            }
        }
        Ok(false)
    }

    /// Applies the defaults and checks the header, in the order a reader hits the problems.
    fn finish(
        self,
        path: &Path,
        data_offset: usize,
        header_lines: usize,
    ) -> Result<PcdHeader, ReadError> {
        let bad = |what: String| ReadError::malformed(path, "header", what);
        let version = self.version.unwrap_or_else(|| "0.7".into());
        let v07 = is_v07(&version, path)?;
        let names = self
            .fields
            .filter(|f| !f.is_empty())
            .ok_or_else(|| bad("FIELDS line missing or empty".into()))?;
        let n = names.len();
        let list = |key: &str, v: Option<Vec<String>>, default: Option<&str>| match (v, default) {
            (Some(v), _) if v.len() == n => Ok(v),
            (Some(v), _) => Err(bad(format!(
                "{key} has {} entries, FIELDS has {n}",
                v.len()
            ))),
            // v0.5/0.6 files may lack SIZE and TYPE (then 4-byte floats); COUNT defaults to 1 always.
            (None, Some(d)) => Ok(vec![d.to_string(); n]),
            (None, None) => Err(bad(format!("{key} line missing"))),
        };
        let sizes = list("SIZE", self.sizes, (!v07).then_some("4"))?;
        let types = list("TYPE", self.types, (!v07).then_some("F"))?;
        let counts = list("COUNT", self.counts, Some("1"))?;
        let (fields, point_size) = typed_fields(names, sizes, types, counts, path)?;
        let (xyz, label, time) = named_fields(&fields, path)?;
        let (width, height, points) = dimensions(self.width, self.height, self.points, path)?;
        let to_u32 = |key: &str, v: u64| {
            u32::try_from(v).map_err(|_| bad(format!("{key} {v} is larger than {}", u32::MAX)))
        };
        let encoding = self
            .encoding
            .ok_or_else(|| bad("DATA line missing".into()))?;
        Ok(PcdHeader {
            version,
            fields,
            width: to_u32("WIDTH", width)?,
            height: to_u32("HEIGHT", height)?,
            points: usize::try_from(points)
                .map_err(|_| bad(format!("POINTS {points} does not fit in memory")))?,
            encoding,
            point_size,
            data_offset,
            header_lines,
            xyz,
            label,
            time,
        })
    }
}

/// Whether VERSION is 0.7 (SIZE and TYPE required) rather than 0.5 or 0.6; other versions are
/// unsupported.
fn is_v07(version: &str, path: &Path) -> Result<bool, ReadError> {
    match version {
        ".7" | "0.7" => Ok(true),
        ".5" | "0.5" | ".6" | "0.6" => Ok(false),
        other => Err(ReadError::Unsupported {
            path: path.to_path_buf(),
            what: format!("PCD VERSION {other} (this reader knows 0.5, 0.6 and 0.7)"),
        }),
    }
}

/// The fields from the FIELDS, SIZE, TYPE and COUNT entries (of equal length), and the point size in
/// bytes, checked not to overflow.
fn typed_fields(
    names: Vec<String>,
    sizes: Vec<String>,
    types: Vec<String>,
    counts: Vec<String>,
    path: &Path,
) -> Result<(Vec<PcdField>, usize), ReadError> {
    let bad = |what: String| ReadError::malformed(path, "header", what);
    let mut fields = Vec::with_capacity(names.len());
    let mut point_size = 0usize;
    for (((name, size), letter), count) in names.into_iter().zip(sizes).zip(types).zip(counts) {
        let size_n: usize = size
            .parse()
            .map_err(|_| bad(format!("field {name}: SIZE `{size}` is not a number")))?;
        let ty = FieldType::from_header(&letter, size_n).ok_or_else(|| {
            bad(format!(
                "field {name}: TYPE `{letter}` with SIZE {size} (expected I or U with 1, 2, 4, 8 or F with 4, 8)"
            ))
        })?;
        let count: usize = count.parse().ok().filter(|&c| c >= 1).ok_or_else(|| {
            bad(format!(
                "field {name}: COUNT `{count}` is not a positive integer"
            ))
        })?;
        point_size = count
            .checked_mul(ty.size())
            .and_then(|s| s.checked_add(point_size))
            .ok_or_else(|| {
                bad(format!(
                    "field {name}: COUNT {count} overflows the point size"
                ))
            })?;
        fields.push(PcdField { name, ty, count });
    }
    Ok((fields, point_size))
}

/// The indices in `fields` of x, y and z, and of `label` and `time` when present.
type NamedFields = ([usize; 3], Option<usize>, Option<usize>);

/// The indices of x, y and z (required) and of `label` and `time` (optional), each a single value
/// given once.
fn named_fields(fields: &[PcdField], path: &Path) -> Result<NamedFields, ReadError> {
    let bad = |what: String| ReadError::malformed(path, "header", what);
    let mut special = [None; 5];
    for (slot, required) in special.iter_mut().zip(["x", "y", "z", "label", "time"]) {
        let found: Vec<usize> = (0..fields.len())
            .filter(|&k| fields[k].name == required)
            .collect();
        match found.as_slice() {
            [] if required == "label" || required == "time" => {}
            [] => {
                return Err(bad(format!(
                    "field {required} missing (x, y and z are required)"
                )));
            }
            [k] if fields[*k].count == 1 => *slot = Some(*k),
            [k] => {
                return Err(ReadError::Unsupported {
                    path: path.to_path_buf(),
                    what: format!("field {required} with COUNT {}", fields[*k].count),
                });
            }
            _ => return Err(bad(format!("field {required} given more than once"))),
        }
    }
    let [Some(kx), Some(ky), Some(kz), label, time] = special else {
        return Err(bad("fields x, y and z are required".into()));
    };
    Ok(([kx, ky, kz], label, time))
}

/// WIDTH, HEIGHT and the point count from the lines given: HEIGHT defaults to 1, POINTS must equal
/// WIDTH × HEIGHT, and old files may give only POINTS.
fn dimensions(
    width: Option<u64>,
    height: Option<u64>,
    points: Option<u64>,
    path: &Path,
) -> Result<(u64, u64, u64), ReadError> {
    let bad = |what: String| ReadError::malformed(path, "header", what);
    match (width, height, points) {
        (Some(w), h, p) => {
            let h = h.unwrap_or(1);
            let wh = w
                .checked_mul(h)
                .ok_or_else(|| bad(format!("WIDTH {w} x HEIGHT {h} overflows")))?;
            if let Some(p) = p.filter(|&p| p != wh) {
                return Err(bad(format!(
                    "POINTS {p} is not WIDTH {w} x HEIGHT {h} = {wh}"
                )));
            }
            Ok((w, h, wh))
        }
        // Old files may give only POINTS: an unorganized cloud.
        (None, None, Some(p)) => Ok((p, 1, p)),
        (None, _, _) => Err(bad("WIDTH line missing".into())),
    }
}

impl PcdHeader {
    /// The byte offset of field `k` within a point.
    pub(super) fn offset(&self, k: usize) -> usize {
        self.fields[..k].iter().map(|f| f.ty.size() * f.count).sum()
    }

    /// The fields as `x F4, y F4, z F4, rgb U4`.
    pub fn fields_text(&self) -> String {
        let names: Vec<String> = self.fields.iter().map(|f| f.to_string()).collect();
        names.join(", ")
    }
}
