//! `sensor_msgs/PointCloud2`: decoding (ROS 2 CDR and ROS 1) into a [`PointCloud`], and CDR encoding.
//!
//! Takes one serialized message; gives its header stamp, frame and finite points. Follows the message
//! definition (`sensor_msgs/msg/PointCloud2.msg`, `PointField.msg`): every field's datatype (INT8 ..
//! FLOAT64), offset and count, `point_step`, `row_step`, `is_bigendian`, organized (height > 1) and
//! unorganized clouds. Non-finite points are dropped; (0,0,0) points are dropped only in organized
//! clouds that are not dense, which is how the RealSense wrapper marks invalid pixels. A field named
//! `label` (any integer type) becomes the cloud's labels. Little-endian float32 x y z take a fast path.

use super::cdr::{DecodeError, Decoder, Encoder, Encoding};
use crate::cloud::PointCloud;

/// `sensor_msgs/PointField` datatypes.
pub mod datatype {
    pub const INT8: u8 = 1;
    pub const UINT8: u8 = 2;
    pub const INT16: u8 = 3;
    pub const UINT16: u8 = 4;
    pub const INT32: u8 = 5;
    pub const UINT32: u8 = 6;
    pub const FLOAT32: u8 = 7;
    pub const FLOAT64: u8 = 8;
}

/// The size in bytes of a PointField datatype, `None` for an unknown one.
pub fn datatype_size(datatype: u8) -> Option<usize> {
    match datatype {
        1 | 2 => Some(1),
        3 | 4 => Some(2),
        5..=7 => Some(4),
        8 => Some(8),
        _ => None,
    }
}

/// The ROS name of a datatype.
pub fn datatype_name(datatype: u8) -> &'static str {
    match datatype {
        1 => "INT8",
        2 => "UINT8",
        3 => "INT16",
        4 => "UINT16",
        5 => "INT32",
        6 => "UINT32",
        7 => "FLOAT32",
        8 => "FLOAT64",
        _ => "UNKNOWN",
    }
}

/// One `sensor_msgs/PointField`.
#[derive(Debug, Clone, PartialEq)]
pub struct PointField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
    pub count: u32,
}

/// A parsed PointCloud2 message; `data` borrows the serialized bytes.
#[derive(Debug, Clone)]
pub struct PointCloud2<'a> {
    /// Header stamp in nanoseconds since the epoch (0 when the publisher left it unset).
    pub stamp_ns: i64,
    pub frame_id: &'a str,
    pub height: u32,
    pub width: u32,
    pub fields: Vec<PointField>,
    pub is_bigendian: bool,
    pub point_step: u32,
    pub row_step: u32,
    pub data: &'a [u8],
    pub is_dense: bool,
}

/// Points a decode dropped, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DropCounts {
    pub non_finite: u64,
    pub zero_invalid: u64,
}

impl<'a> PointCloud2<'a> {
    /// Parses the message from `bytes` in `encoding`.
    pub fn parse(bytes: &'a [u8], encoding: Encoding) -> Result<Self, DecodeError> {
        let mut d = Decoder::new(bytes, encoding)?;
        let (stamp_ns, frame_id) = d.header()?;
        let height = d.u32()?;
        let width = d.u32()?;
        // A PointField takes at least 4 (name length) + 4 + 1 + 4 bytes.
        let n_fields = d.sequence_len(13)?;
        let mut fields = Vec::with_capacity(n_fields);
        for _ in 0..n_fields {
            let name = d.string()?.to_string();
            let offset = d.u32()?;
            let datatype = d.u8()?;
            let count = d.u32()?;
            fields.push(PointField {
                name,
                offset,
                datatype,
                count,
            });
        }
        let is_bigendian = d.bool()?;
        let point_step = d.u32()?;
        let row_step = d.u32()?;
        let data = d.byte_sequence()?;
        let is_dense = d.bool()?;
        Ok(Self {
            stamp_ns,
            frame_id,
            height,
            width,
            fields,
            is_bigendian,
            point_step,
            row_step,
            data,
            is_dense,
        })
    }

    /// The field called `name`.
    pub fn field(&self, name: &str) -> Option<&PointField> {
        self.fields.iter().find(|f| f.name == name)
    }

    /// The fields as `name:TYPE@offset` words, with the point step.
    pub fn fields_summary(&self) -> String {
        let mut s: Vec<String> = self
            .fields
            .iter()
            .map(|f| {
                let count = if f.count > 1 {
                    format!("[{}]", f.count)
                } else {
                    String::new()
                };
                format!(
                    "{}:{}{}@{}",
                    f.name,
                    datatype_name(f.datatype),
                    count,
                    f.offset
                )
            })
            .collect();
        s.push(format!("(point_step {})", self.point_step));
        s.join(" ")
    }

    fn coordinate(&self, name: &str) -> Result<(usize, u8), DecodeError> {
        let f = self.field(name).ok_or_else(|| DecodeError {
            at: 0,
            what: format!("PointCloud2 has no field `{name}`"),
        })?;
        self.checked_field(f)
    }

    fn checked_field(&self, f: &PointField) -> Result<(usize, u8), DecodeError> {
        let size = datatype_size(f.datatype).ok_or_else(|| DecodeError {
            at: 0,
            what: format!("field `{}` has unknown datatype {}", f.name, f.datatype),
        })?;
        if u64::from(f.offset) + size as u64 > u64::from(self.point_step) {
            return Err(DecodeError {
                at: 0,
                what: format!(
                    "field `{}` at offset {} ({} bytes) overruns point_step {}",
                    f.name, f.offset, size, self.point_step
                ),
            });
        }
        Ok((f.offset as usize, f.datatype))
    }

    /// Decodes the finite points (and labels) into `cloud`, replacing its content and reusing its
    /// allocations.
    pub fn decode_into(&self, cloud: &mut PointCloud) -> Result<DropCounts, DecodeError> {
        let x = self.coordinate("x")?;
        let y = self.coordinate("y")?;
        let z = self.coordinate("z")?;
        let label = match self.field("label") {
            Some(f) if f.datatype != datatype::FLOAT32 && f.datatype != datatype::FLOAT64 => {
                Some(self.checked_field(f)?)
            }
            _ => None,
        };
        let (w, h) = (u64::from(self.width), u64::from(self.height));
        let step = u64::from(self.point_step);
        let row_step = u64::from(self.row_step);
        let row_bytes = w.saturating_mul(step);
        if h > 1 && row_step < row_bytes {
            return Err(DecodeError {
                at: 0,
                what: format!("row_step {row_step} is less than width {w} × point_step {step}"),
            });
        }
        let need = if h == 0 || w == 0 {
            0
        } else {
            (h - 1).saturating_mul(row_step).saturating_add(row_bytes)
        };
        if (self.data.len() as u64) < need {
            return Err(DecodeError {
                at: 0,
                what: format!(
                    "data holds {} bytes, {w}×{h} points of step {step} (row_step {row_step}) need {need}",
                    self.data.len()
                ),
            });
        }
        if w == 0 || h == 0 {
            // No points, whatever row_step says (the rows below would index past the data).
            cloud.points.clear();
            cloud.labels = label.map(|_| Vec::new());
            cloud.organized = None;
            return Ok(DropCounts::default());
        }
        let row_stride = if h > 1 { row_step } else { row_bytes } as usize;
        let step = step as usize;
        let drop_zero = h > 1 && !self.is_dense;
        let n = (w * h) as usize;
        cloud.organized = (h > 1).then_some((self.width, self.height));
        let mut dropped = DropCounts::default();
        let fast = !self.is_bigendian
            && x.1 == datatype::FLOAT32
            && y.1 == datatype::FLOAT32
            && z.1 == datatype::FLOAT32;
        let big = self.is_bigendian;
        let rows =
            (0..h as usize).map(|r| &self.data[r * row_stride..r * row_stride + w as usize * step]);
        if fast && y.0 == x.0 + 4 && z.0 == x.0 + 8 {
            let mut labels = label.map(|_| cloud.labels.take().unwrap_or_default());
            decode_packed_xyz(
                rows,
                n,
                step,
                x.0,
                drop_zero,
                &mut cloud.points,
                labels.as_mut().zip(label),
                &mut dropped,
            );
            cloud.labels = labels;
            return Ok(dropped);
        }
        cloud.points.clear();
        let mut labels = match (label, cloud.labels.take()) {
            (Some(_), Some(mut l)) => {
                l.clear();
                Some(l)
            }
            (Some(_), None) => Some(Vec::new()),
            (None, _) => None,
        };
        cloud.points.reserve(n);
        for row in rows {
            for pt in row.chunks_exact(step.max(1)).take(w as usize) {
                let p = if fast {
                    [le_f32(pt, x.0), le_f32(pt, y.0), le_f32(pt, z.0)]
                } else {
                    [
                        value(pt, x.0, x.1, big) as f32,
                        value(pt, y.0, y.1, big) as f32,
                        value(pt, z.0, z.1, big) as f32,
                    ]
                };
                if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
                    dropped.non_finite += 1;
                    continue;
                }
                if drop_zero && p == [0.0, 0.0, 0.0] {
                    dropped.zero_invalid += 1;
                    continue;
                }
                cloud.points.push(p);
                if let (Some(l), Some((off, ty))) = (labels.as_mut(), label) {
                    l.push(value(pt, off, ty, big).clamp(0.0, 255.0) as u8);
                }
            }
        }
        cloud.labels = labels;
        Ok(dropped)
    }
}

/// The fast path: little-endian float32 x y z stored together at `offset` of every point, and a
/// label at `label`'s offset and integer datatype. Every point is read in one pass that the
/// compiler keeps free of per-point branches and capacity checks (an exact-size extend per row,
/// into buffers that keep their allocation from frame to frame), which also counts the points to
/// drop (non-finite, and zeros when `drop_zero`); only when there are any are they removed, in
/// place.
#[allow(clippy::too_many_arguments)]
fn decode_packed_xyz<'a>(
    rows: impl Iterator<Item = &'a [u8]>,
    n: usize,
    step: usize,
    offset: usize,
    drop_zero: bool,
    points: &mut Vec<[f32; 3]>,
    labels: Option<(&mut Vec<u8>, (usize, u8))>,
    dropped: &mut DropCounts,
) {
    const EXP: u32 = 0x7f80_0000;
    let bits = |pt: &[u8], k: usize| {
        let at = offset + 4 * k;
        u32::from_le_bytes(
            pt[at..at + 4]
                .try_into()
                .expect("offset + 12 <= point_step was checked"),
        )
    };
    // Non-finite: an all-ones exponent; zero: +0 or -0 in all three.
    let finite = |b: [u32; 3]| (b[0] & EXP != EXP) & (b[1] & EXP != EXP) & (b[2] & EXP != EXP);
    let zero = |b: [u32; 3]| drop_zero & ((b[0] | b[1] | b[2]) & 0x7fff_ffff == 0);
    // Local vectors and counter, which the compiler keeps in registers through the loops.
    let mut out = std::mem::take(points);
    out.clear();
    out.reserve(n);
    let mut bad = 0usize;
    let mut labels = labels.map(|(l, field)| {
        let mut local = std::mem::take(l);
        local.clear();
        local.reserve(n);
        (l, local, field)
    });
    match &mut labels {
        None => {
            for row in rows {
                for pt in row.chunks_exact(step) {
                    let b = [bits(pt, 0), bits(pt, 1), bits(pt, 2)];
                    bad += usize::from(!finite(b) | zero(b));
                    out.push(b.map(f32::from_bits));
                }
            }
        }
        Some((_, local, (off, ty))) => {
            let (off, ty) = (*off, *ty);
            for row in rows {
                for pt in row.chunks_exact(step) {
                    let b = [bits(pt, 0), bits(pt, 1), bits(pt, 2)];
                    bad += usize::from(!finite(b) | zero(b));
                    out.push(b.map(f32::from_bits));
                    local.push(if ty == datatype::UINT8 {
                        pt[off]
                    } else {
                        value(pt, off, ty, false).clamp(0.0, 255.0) as u8
                    });
                }
            }
        }
    }
    *points = out;
    let mut labels = labels.map(|(l, local, _)| {
        *l = local;
        l
    });
    if bad == 0 {
        return;
    }
    let mut kept = 0;
    for i in 0..points.len() {
        let b = points[i].map(f32::to_bits);
        if !finite(b) {
            dropped.non_finite += 1;
        } else if zero(b) {
            dropped.zero_invalid += 1;
        } else {
            points[kept] = points[i];
            if let Some(l) = labels.as_mut() {
                l[kept] = l[i];
            }
            kept += 1;
        }
    }
    points.truncate(kept);
    if let Some(l) = labels {
        l.truncate(kept);
    }
}

fn le_f32(pt: &[u8], off: usize) -> f32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&pt[off..off + 4]);
    f32::from_le_bytes(b)
}

/// One value of a field, offsets already checked against point_step (== pt.len()).
fn value(pt: &[u8], off: usize, datatype: u8, big_endian: bool) -> f64 {
    fn get<const N: usize>(pt: &[u8], off: usize, big: bool) -> [u8; N] {
        let mut b = [0u8; N];
        b.copy_from_slice(&pt[off..off + N]);
        if big {
            b.reverse();
        }
        b
    }
    match datatype {
        datatype::INT8 => f64::from(pt[off] as i8),
        datatype::UINT8 => f64::from(pt[off]),
        datatype::INT16 => f64::from(i16::from_le_bytes(get(pt, off, big_endian))),
        datatype::UINT16 => f64::from(u16::from_le_bytes(get(pt, off, big_endian))),
        datatype::INT32 => f64::from(i32::from_le_bytes(get(pt, off, big_endian))),
        datatype::UINT32 => f64::from(u32::from_le_bytes(get(pt, off, big_endian))),
        datatype::FLOAT32 => f64::from(f32::from_le_bytes(get(pt, off, big_endian))),
        datatype::FLOAT64 => f64::from_le_bytes(get(pt, off, big_endian)),
        _ => f64::NAN,
    }
}

/// Encodes `cloud` as a CDR `sensor_msgs/msg/PointCloud2`: unorganized, little endian, dense, fields
/// x y z FLOAT32 (point_step 12), plus `label` UINT8 at offset 12 (point_step 16) when labelled.
pub fn encode_cdr(e: &mut Encoder, stamp_s: f64, frame_id: &str, cloud: &PointCloud) {
    let n = cloud.points.len();
    let labels = cloud.labels.as_deref().filter(|l| l.len() == n);
    let step: usize = if labels.is_some() { 16 } else { 12 };
    e.reset();
    e.reserve(n * step + 128);
    e.header(stamp_s, frame_id);
    e.u32(1);
    e.u32(u32::try_from(n).expect("a cloud of more than 4 billion points"));
    let mut fields: Vec<(&str, u32, u8)> = vec![
        ("x", 0, datatype::FLOAT32),
        ("y", 4, datatype::FLOAT32),
        ("z", 8, datatype::FLOAT32),
    ];
    if labels.is_some() {
        fields.push(("label", 12, datatype::UINT8));
    }
    e.sequence_len(fields.len());
    for (name, offset, ty) in fields {
        e.string(name);
        e.u32(offset);
        e.u8(ty);
        e.u32(1);
    }
    e.bool(false);
    e.u32(step as u32);
    e.u32((n * step) as u32);
    e.sequence_len(n * step);
    for (i, p) in cloud.points.iter().enumerate() {
        let mut b = [0u8; 16];
        for (k, c) in p.iter().enumerate() {
            b[k * 4..k * 4 + 4].copy_from_slice(&c.to_le_bytes());
        }
        if let Some(l) = labels {
            b[12] = l[i];
        }
        e.raw(&b[..step]);
    }
    e.bool(true);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-built message: `fields` (name, offset, datatype), point bytes given per point.
    // One argument per message field keeps each test's layout readable at the call.
    #[allow(clippy::too_many_arguments)]
    fn message(
        height: u32,
        width: u32,
        fields: &[(&str, u32, u8)],
        big: bool,
        step: u32,
        row_step: u32,
        data: &[u8],
        dense: bool,
    ) -> Vec<u8> {
        let mut e = Encoder::new();
        e.header(12.5, "cam");
        e.u32(height);
        e.u32(width);
        e.sequence_len(fields.len());
        for (name, off, ty) in fields {
            e.string(name);
            e.u32(*off);
            e.u8(*ty);
            e.u32(1);
        }
        e.bool(big);
        e.u32(step);
        e.u32(row_step);
        e.sequence_len(data.len());
        e.raw(data);
        e.bool(dense);
        e.as_bytes().to_vec()
    }

    #[test]
    fn empty_cloud_decodes_to_no_points() {
        let xyz = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)];
        let m = message(1, 0, &xyz, false, 12, 0, &[], true);
        let msg = PointCloud2::parse(&m, Encoding::Cdr).unwrap();
        let mut c = PointCloud::default();
        msg.decode_into(&mut c).unwrap();
        assert!(c.is_empty());
        assert_eq!(msg.stamp_ns, 12_500_000_000);
        assert_eq!(msg.frame_id, "cam");
    }

    #[test]
    fn big_endian_float64_int16_with_padding() {
        // x FLOAT64 @0, y INT16 @8, z FLOAT32 @12, step 20 (4 bytes padding).
        let fields = [("z", 12, 7), ("x", 0, 8), ("y", 8, 3)];
        let mut data = Vec::new();
        for (x, y, z) in [(1.5f64, -3i16, 2.0f32), (f64::NAN, 1, 1.0)] {
            data.extend_from_slice(&x.to_be_bytes());
            data.extend_from_slice(&y.to_be_bytes());
            data.extend_from_slice(&[0, 0]);
            data.extend_from_slice(&z.to_be_bytes());
            data.extend_from_slice(&[9, 9, 9, 9]);
        }
        let m = message(1, 2, &fields, true, 20, 40, &data, false);
        let msg = PointCloud2::parse(&m, Encoding::Cdr).unwrap();
        let mut c = PointCloud::default();
        let d = msg.decode_into(&mut c).unwrap();
        assert_eq!(c.points, vec![[1.5, -3.0, 2.0]]);
        assert_eq!(d.non_finite, 1);
    }

    #[test]
    fn organized_not_dense_drops_zeros_and_honours_row_step() {
        // 2×2, step 12, row_step 28 (4 padding bytes per row).
        let xyz = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)];
        let mut data = Vec::new();
        for row in [
            [[0.0f32, 0.0, 0.0], [1.0, 2.0, 3.0]],
            [[4.0, 5.0, 6.0], [0.0, 0.0, 0.0]],
        ] {
            for p in row {
                for c in p {
                    data.extend_from_slice(&c.to_le_bytes());
                }
            }
            data.extend_from_slice(&[0xff; 4]);
        }
        let m = message(2, 2, &xyz, false, 12, 28, &data, false);
        let msg = PointCloud2::parse(&m, Encoding::Cdr).unwrap();
        let mut c = PointCloud::default();
        let d = msg.decode_into(&mut c).unwrap();
        assert_eq!(c.points, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        assert_eq!(c.organized, Some((2, 2)));
        assert_eq!(d.zero_invalid, 2);
        // Organized but dense: zeros are real points.
        let m = message(2, 2, &xyz, false, 12, 28, &data, true);
        PointCloud2::parse(&m, Encoding::Cdr)
            .unwrap()
            .decode_into(&mut c)
            .unwrap();
        assert_eq!(c.len(), 4);
        // Unorganized: zeros are real points.
        let m = message(1, 4, &xyz, false, 12, 48, &[0u8; 48], false);
        PointCloud2::parse(&m, Encoding::Cdr)
            .unwrap()
            .decode_into(&mut c)
            .unwrap();
        assert_eq!(c.points, vec![[0.0; 3]; 4]);
        assert_eq!(c.organized, None);
    }

    /// The packed fast path against the general per-field one on the same points: x y z packed
    /// (fast) and the same values in another field order (general), with NaN, infinite, zero and
    /// negative-zero points, labels of two integer types, decoded twice into one reused cloud.
    #[test]
    fn packed_fast_path_equals_the_general_path() {
        let values: Vec<([f32; 3], u16)> = vec![
            ([1.0, 2.0, 3.0], 1),
            ([f32::NAN, 0.5, 1.0], 1),
            ([0.0, 0.0, 0.0], 0),
            ([-0.0, 0.0, -0.0], 1),
            ([0.0, f32::INFINITY, 2.0], 0),
            ([-4.5, 0.25, 7.0], 300),
            ([0.0, 0.0, 1e-30], 1),
            ([9.0, -9.0, f32::NEG_INFINITY], 1),
            ([0.5, 0.5, 0.5], 0),
        ];
        for (label_type, label_bytes) in [(datatype::UINT8, 1usize), (datatype::UINT16, 2)] {
            // Fast: x@0 y@4 z@8 label@12; general: label@0 z@4 y@8 x@12. Step 16 in both.
            let packed = [
                ("x", 0, 7),
                ("y", 4, 7),
                ("z", 8, 7),
                ("label", 12, label_type),
            ];
            let shuffled = [
                ("label", 0, label_type),
                ("z", 4, 7),
                ("y", 8, 7),
                ("x", 12, 7),
            ];
            let bytes = |order: [usize; 3], label_at: usize| {
                let mut data = Vec::new();
                for (p, l) in &values {
                    let mut b = [0u8; 16];
                    for (k, &at) in order.iter().enumerate() {
                        b[at..at + 4].copy_from_slice(&p[k].to_le_bytes());
                    }
                    b[label_at..label_at + label_bytes]
                        .copy_from_slice(&l.to_le_bytes()[..label_bytes]);
                    data.extend_from_slice(&b);
                }
                data
            };
            let fast_data = bytes([0, 4, 8], 12);
            let general_data = bytes([12, 8, 4], 0);
            let mut fast = PointCloud::default();
            let mut general = PointCloud::default();
            // Organized 3×3 not dense (zeros dropped), then unorganized 1×9 (zeros kept), then 3×3
            // again: the reused buffers hold the previous frame's points at each decode.
            for (h, w, dense) in [(3, 3, false), (1, 9, false), (3, 3, false), (3, 3, true)] {
                let a = message(h, w, &packed, false, 16, w * 16, &fast_data, dense);
                let b = message(h, w, &shuffled, false, 16, w * 16, &general_data, dense);
                let da = PointCloud2::parse(&a, Encoding::Cdr)
                    .unwrap()
                    .decode_into(&mut fast)
                    .unwrap();
                let db = PointCloud2::parse(&b, Encoding::Cdr)
                    .unwrap()
                    .decode_into(&mut general)
                    .unwrap();
                assert_eq!(da, db, "{h}x{w}");
                assert_eq!(fast, general, "{h}x{w}");
                assert_eq!(da.non_finite, 3);
                let zeros = if h > 1 && !dense { 2 } else { 0 };
                assert_eq!(da.zero_invalid, zeros);
                assert_eq!(fast.len(), 9 - 3 - zeros as usize);
                let l = fast.labels.as_ref().unwrap();
                assert_eq!(l.len(), fast.len());
                // 300 saturates to 255 as a UINT16 label; as UINT8 its low byte is 44.
                assert!(l.contains(&if label_bytes == 1 { 44 } else { 255 }));
            }
        }
    }

    #[test]
    fn short_data_and_bad_offsets_are_errors() {
        let xyz = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)];
        let m = message(1, 3, &xyz, false, 12, 36, &[0u8; 35], true);
        let e = PointCloud2::parse(&m, Encoding::Cdr)
            .unwrap()
            .decode_into(&mut PointCloud::default())
            .unwrap_err();
        assert!(e.what.contains("35 bytes"), "{e}");
        let bad = [("x", 0, 7), ("y", 4, 7), ("z", 10, 7)];
        let m = message(1, 1, &bad, false, 12, 12, &[0u8; 12], true);
        assert!(
            PointCloud2::parse(&m, Encoding::Cdr)
                .unwrap()
                .decode_into(&mut PointCloud::default())
                .is_err()
        );
        let nox = [("y", 4, 7), ("z", 8, 7)];
        let m = message(1, 1, &nox, false, 12, 12, &[0u8; 12], true);
        assert!(
            PointCloud2::parse(&m, Encoding::Cdr)
                .unwrap()
                .decode_into(&mut PointCloud::default())
                .is_err()
        );
    }

    #[test]
    fn encode_round_trip_with_labels() {
        let cloud = PointCloud {
            points: vec![[1.0, -2.0, 3.5], [0.0, 0.0, 0.0]],
            labels: Some(vec![1, 0]),
            organized: None,
            times: None,
        };
        let mut e = Encoder::new();
        encode_cdr(&mut e, 3.25, "lidar", &cloud);
        let msg = PointCloud2::parse(e.as_bytes(), Encoding::Cdr).unwrap();
        assert_eq!(msg.point_step, 16);
        assert_eq!(msg.stamp_ns, 3_250_000_000);
        let mut back = PointCloud::default();
        msg.decode_into(&mut back).unwrap();
        assert_eq!(back, cloud);
    }
}
