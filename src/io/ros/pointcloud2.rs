//! `sensor_msgs/PointCloud2`: decoding (ROS 2 CDR and ROS 1) into a [`PointCloud`], and CDR encoding.
//!
//! Takes one serialized message; gives its header stamp, frame and finite points. Follows the message
//! definition (`sensor_msgs/msg/PointCloud2.msg`, `PointField.msg`): every field's datatype (INT8 ..
//! FLOAT64), offset and count, `point_step`, `row_step`, `is_bigendian`, organized (height > 1) and
//! unorganized clouds. Non-finite points are dropped; (0,0,0) points are dropped only in organized
//! clouds that are not dense, which is how the RealSense wrapper marks invalid pixels. A field named
//! `label` (any integer type) becomes the cloud's labels. A FLOAT32 or FLOAT64 field named `time`
//! becomes the cloud's times: seconds after the header stamp (negative before it), the convention of
//! velodyne_pointcloud's `time` and of what [`encode_cdr`] writes; a kept point whose time is not
//! finite makes the message an error. Other drivers' per-point times are left alone, since their
//! origin or unit differs and is not in the message: Ouster's `t` (UINT32 ns from the scan's first
//! column, whose stamp need not be the header's), Hesai's and Robosense's `timestamp` (FLOAT64
//! absolute seconds), Livox's `timestamp` (absolute ns), an integer `time`. Little-endian float32 x y
//! z take a fast path, with or without times.

use super::cdr::{DecodeError, Decoder, Encoder, Encoding};
use crate::cloud::PointCloud;

/// A field's checked offset in the point and its datatype.
type FieldAt = (usize, u8);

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

    /// Where the points' times come from, for `startrack info`: the `time` field, or which other
    /// time field is left alone and why; `None` when there is no such field.
    pub fn times_summary(&self) -> Option<String> {
        if let Some(f) = self.field("time") {
            return Some(
                if f.datatype == datatype::FLOAT32 || f.datatype == datatype::FLOAT64 {
                    "field `time` (seconds after the header stamp)".to_string()
                } else {
                    format!(
                        "none: field `time` is {}, read only as FLOAT32 or FLOAT64 seconds",
                        datatype_name(f.datatype)
                    )
                },
            );
        }
        [
            ("t", "Ouster's: ns from the scan's first column"),
            (
                "timestamp",
                "absolute: s for Hesai and Robosense, ns for Livox",
            ),
        ]
        .into_iter()
        .find(|(name, _)| self.field(name).is_some())
        .map(|(name, why)| format!("none: field `{name}` is not read ({why})"))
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

    /// The `time` field when it is ours to read: FLOAT32 or FLOAT64, one value per point.
    fn time_field(&self) -> Result<Option<(usize, u8)>, DecodeError> {
        match self.field("time") {
            Some(f) if f.datatype == datatype::FLOAT32 || f.datatype == datatype::FLOAT64 => {
                if f.count > 1 {
                    return Err(DecodeError {
                        at: 0,
                        what: format!(
                            "field `time` has count {} (expected 1: seconds after the header stamp)",
                            f.count
                        ),
                    });
                }
                Ok(Some(self.checked_field(f)?))
            }
            _ => Ok(None),
        }
    }

    /// Decodes the finite points (and labels and times) into `cloud`, replacing its content and
    /// reusing its allocations.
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
        let time = self.time_field()?;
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
            cloud.times = time.map(|_| Vec::new());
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
            // Every point's time first, in a pass of its own: the point loops stay as they are
            // without times, and the times are then compacted with the points.
            let mut times = time.map(|(off, ty)| {
                let mut t = cloud.times.take().unwrap_or_default();
                t.clear();
                t.reserve(n);
                for row in rows.clone() {
                    t.extend(
                        row.chunks_exact(step)
                            .map(|pt| time_value(pt, off, ty, false)),
                    );
                }
                t
            });
            decode_packed_xyz(
                rows,
                n,
                step,
                x.0,
                drop_zero,
                &mut cloud.points,
                labels.as_mut().zip(label),
                times.as_mut(),
                &mut dropped,
            );
            cloud.labels = labels;
            cloud.times = times;
            return self.check_times(cloud, dropped, [x, y, z], time);
        }
        cloud.points.clear();
        let mut labels = label.map(|_| emptied(cloud.labels.take()));
        let mut times = time.map(|_| emptied(cloud.times.take()));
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
                if let (Some(t), Some((off, ty))) = (times.as_mut(), time) {
                    t.push(time_value(pt, off, ty, big));
                }
            }
        }
        cloud.labels = labels;
        cloud.times = times;
        self.check_times(cloud, dropped, [x, y, z], time)
    }

    /// `dropped` when every kept point's time is finite, else an error naming the first such point
    /// by its index in the message (found by a second pass, on this error path only).
    fn check_times(
        &self,
        cloud: &PointCloud,
        dropped: DropCounts,
        xyz: [FieldAt; 3],
        time: Option<FieldAt>,
    ) -> Result<DropCounts, DecodeError> {
        let (Some(times), Some((off, ty))) = (&cloud.times, time) else {
            return Ok(dropped);
        };
        if times.iter().all(|t| t.is_finite()) {
            return Ok(dropped);
        }
        let big = self.is_bigendian;
        let drop_zero = self.height > 1 && !self.is_dense;
        let step = (self.point_step as usize).max(1);
        let row_stride = if self.height > 1 {
            self.row_step as usize
        } else {
            self.width as usize * step
        };
        let mut index = 0usize;
        for r in 0..self.height as usize {
            let row = &self.data[r * row_stride..r * row_stride + self.width as usize * step];
            for pt in row.chunks_exact(step) {
                let p = xyz.map(|(o, t)| value(pt, o, t, big) as f32);
                let kept = p.iter().all(|c| c.is_finite()) && !(drop_zero && p == [0.0; 3]);
                let t = time_value(pt, off, ty, big);
                if kept && !t.is_finite() {
                    return Err(DecodeError {
                        at: 0,
                        what: format!(
                            "point {index}: field `time` is {t} for a point with finite x y z (expected seconds after the header stamp)"
                        ),
                    });
                }
                index += 1;
            }
        }
        Err(DecodeError {
            at: 0,
            what: "field `time` is not finite for a point with finite x y z".into(),
        })
    }
}

/// A point's time in seconds (FLOAT32 or FLOAT64), offsets already checked.
fn time_value(pt: &[u8], off: usize, datatype: u8, big_endian: bool) -> f32 {
    if datatype == datatype::FLOAT32 && !big_endian {
        le_f32(pt, off)
    } else {
        value(pt, off, datatype, big_endian) as f32
    }
}

/// The fast path: little-endian float32 x y z stored together at `offset` of every point, a label at
/// `label`'s offset and integer datatype, and `times` already read (one per point), compacted with
/// the points. Every point is read in one pass that the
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
    mut times: Option<&mut Vec<f32>>,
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
            if let Some(t) = times.as_mut() {
                t[kept] = t[i];
            }
            kept += 1;
        }
    }
    points.truncate(kept);
    if let Some(l) = labels {
        l.truncate(kept);
    }
    if let Some(t) = times {
        t.truncate(kept);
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
/// x y z FLOAT32 (point_step 12), plus `label` UINT8 at offset 12 (point_step 16) when labelled,
/// plus `time` FLOAT32 (seconds after `stamp_s`) after them (offset 12 or 16, point_step 16 or 20)
/// when the cloud has times.
pub fn encode_cdr(e: &mut Encoder, stamp_s: f64, frame_id: &str, cloud: &PointCloud) {
    let n = cloud.points.len();
    let labels = cloud.labels.as_deref().filter(|l| l.len() == n);
    let times = cloud.times.as_deref().filter(|t| t.len() == n);
    let time_at: usize = if labels.is_some() { 16 } else { 12 };
    let step = if times.is_some() {
        time_at + 4
    } else {
        time_at
    };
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
    if times.is_some() {
        fields.push(("time", time_at as u32, datatype::FLOAT32));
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
        let mut b = [0u8; 20];
        for (k, c) in p.iter().enumerate() {
            b[k * 4..k * 4 + 4].copy_from_slice(&c.to_le_bytes());
        }
        if let Some(l) = labels {
            b[12] = l[i];
        }
        if let Some(t) = times {
            b[time_at..time_at + 4].copy_from_slice(&t[i].to_le_bytes());
        }
        e.raw(&b[..step]);
    }
    e.bool(true);
}

/// A cloud's buffer for reuse, emptied (its allocation kept), or a new one.
fn emptied<T>(buffer: Option<Vec<T>>) -> Vec<T> {
    let mut buffer = buffer.unwrap_or_default();
    buffer.clear();
    buffer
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
    /// negative-zero points, labels of two integer types, with and without a FLOAT32 time (NaN on
    /// a NaN point, which is dropped with it), decoded twice into one reused cloud.
    #[test]
    fn packed_fast_path_equals_the_general_path() {
        let values: Vec<([f32; 3], u16, f32)> = vec![
            ([1.0, 2.0, 3.0], 1, -0.1),
            ([f32::NAN, 0.5, 1.0], 1, f32::NAN),
            ([0.0, 0.0, 0.0], 0, -0.05),
            ([-0.0, 0.0, -0.0], 1, -0.04),
            ([0.0, f32::INFINITY, 2.0], 0, 0.0),
            ([-4.5, 0.25, 7.0], 300, 0.01),
            ([0.0, 0.0, 1e-30], 1, 0.02),
            ([9.0, -9.0, f32::NEG_INFINITY], 1, f32::INFINITY),
            ([0.5, 0.5, 0.5], 0, 0.115),
        ];
        let cases = [(datatype::UINT8, 1usize), (datatype::UINT16, 2)];
        for ((label_type, label_bytes), timed) in
            cases.into_iter().flat_map(|c| [(c, false), (c, true)])
        {
            // Fast: x@0 y@4 z@8 label@12 time@16; general: time@0 label@4 z@8 y@12 x@16. Step 20.
            let mut packed = vec![
                ("x", 0, 7),
                ("y", 4, 7),
                ("z", 8, 7),
                ("label", 12, label_type),
            ];
            let mut shuffled = vec![
                ("label", 4, label_type),
                ("z", 8, 7),
                ("y", 12, 7),
                ("x", 16, 7),
            ];
            if timed {
                packed.push(("time", 16, datatype::FLOAT32));
                shuffled.insert(0, ("time", 0, datatype::FLOAT32));
            }
            let bytes = |order: [usize; 3], label_at: usize, time_at: usize| {
                let mut data = Vec::new();
                for (p, l, t) in &values {
                    let mut b = [0u8; 20];
                    for (k, &at) in order.iter().enumerate() {
                        b[at..at + 4].copy_from_slice(&p[k].to_le_bytes());
                    }
                    b[label_at..label_at + label_bytes]
                        .copy_from_slice(&l.to_le_bytes()[..label_bytes]);
                    b[time_at..time_at + 4].copy_from_slice(&t.to_le_bytes());
                    data.extend_from_slice(&b);
                }
                data
            };
            let fast_data = bytes([0, 4, 8], 12, 16);
            let general_data = bytes([16, 12, 8], 4, 0);
            let mut fast = PointCloud::default();
            let mut general = PointCloud::default();
            // Organized 3×3 not dense (zeros dropped), then unorganized 1×9 (zeros kept), then 3×3
            // again: the reused buffers hold the previous frame's points at each decode.
            for (h, w, dense) in [(3, 3, false), (1, 9, false), (3, 3, false), (3, 3, true)] {
                let a = message(h, w, &packed, false, 20, w * 20, &fast_data, dense);
                let b = message(h, w, &shuffled, false, 20, w * 20, &general_data, dense);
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
                if timed {
                    // Each kept point has its own time: the times expected, in point order.
                    let expected: Vec<f32> = values
                        .iter()
                        .filter(|(p, _, _)| p.iter().all(|c| c.is_finite()))
                        .filter(|(p, _, _)| !(zeros > 0 && *p == [0.0; 3]))
                        .map(|(_, _, t)| *t)
                        .collect();
                    assert_eq!(fast.times.as_ref(), Some(&expected), "{h}x{w}");
                } else {
                    assert_eq!(fast.times, None);
                }
            }
        }
    }

    /// Decodes `m` into `cloud`; the error text when it fails.
    fn decode(m: &[u8], cloud: &mut PointCloud) -> Result<DropCounts, String> {
        PointCloud2::parse(m, Encoding::Cdr)
            .unwrap()
            .decode_into(cloud)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn times_are_reset_by_a_message_without_them() {
        let mut cloud = PointCloud {
            points: vec![[1.0, 2.0, 3.0]],
            labels: None,
            organized: None,
            times: Some(vec![0.5]),
        };
        let mut e = Encoder::new();
        encode_cdr(&mut e, 1.0, "lidar", &cloud);
        let timed = e.as_bytes().to_vec();
        let xyz = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)];
        let mut data = Vec::new();
        for v in [4.0f32, 5.0, 6.0] {
            data.extend_from_slice(&v.to_le_bytes());
        }
        let plain = message(1, 1, &xyz, false, 12, 12, &data, true);
        let padded = message(
            1,
            1,
            &[("z", 8, 7), ("y", 4, 7), ("x", 0, 8)],
            false,
            16,
            16,
            &[0; 16],
            true,
        );
        let empty = message(1, 0, &xyz, false, 12, 0, &[], true);
        for other in [&plain, &padded, &empty] {
            decode(&timed, &mut cloud).unwrap();
            assert_eq!(cloud.times, Some(vec![0.5]));
            decode(other, &mut cloud).unwrap();
            assert_eq!(cloud.times, None);
        }
    }

    #[test]
    fn float64_big_endian_time_and_other_conventions() {
        // x y z FLOAT32 and time FLOAT64, big endian: the general path.
        let fields = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("time", 12, 8)];
        let mut data = Vec::new();
        for (p, t) in [([1.0f32, 2.0, 3.0], -0.0625f64), ([4.0, 5.0, 6.0], 0.03125)] {
            for c in p {
                data.extend_from_slice(&c.to_be_bytes());
            }
            data.extend_from_slice(&t.to_be_bytes());
        }
        let m = message(1, 2, &fields, true, 20, 40, &data, true);
        let mut cloud = PointCloud::default();
        decode(&m, &mut cloud).unwrap();
        assert_eq!(cloud.times, Some(vec![-0.0625, 0.03125]));
        // Ouster's `t` (UINT32 ns), Hesai's `timestamp` (FLOAT64 absolute) and an integer `time`
        // are not read: their origin is not the header stamp, or their unit not known.
        for fields in [
            [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("t", 12, 6)],
            [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("timestamp", 12, 8)],
            [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("time", 12, 6)],
        ] {
            let m = message(1, 2, &fields, true, 20, 40, &data, true);
            decode(&m, &mut cloud).unwrap();
            assert_eq!(cloud.points, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
            assert_eq!(cloud.times, None, "{fields:?}");
        }
    }

    #[test]
    fn bad_times_are_errors_that_name_the_point() {
        // Point 0 is NaN (dropped, its NaN time with it), point 2 has an infinite time.
        let fields = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("time", 12, 7)];
        let mut data = Vec::new();
        for (p, t) in [(f32::NAN, f32::NAN), (1.0, 0.0), (2.0, f32::INFINITY)] {
            for v in [p, p, p, t] {
                data.extend_from_slice(&v.to_le_bytes());
            }
        }
        for (h, w) in [(1, 3), (3, 1)] {
            let m = message(h, w, &fields, false, 16, 16 * w, &data, true);
            let e = decode(&m, &mut PointCloud::default()).unwrap_err();
            assert!(e.contains("point 2: field `time` is inf"), "{e}");
        }
        // The general path (time before x y z).
        let shuffled = [("x", 4, 7), ("y", 8, 7), ("z", 12, 7), ("time", 0, 7)];
        let mut data = Vec::new();
        for (p, t) in [(1.0f32, 0.0f32), (2.0, f32::NAN)] {
            for v in [t, p, p, p] {
                data.extend_from_slice(&v.to_le_bytes());
            }
        }
        let m = message(1, 2, &shuffled, false, 16, 32, &data, true);
        let e = decode(&m, &mut PointCloud::default()).unwrap_err();
        assert!(e.contains("point 1: field `time` is NaN"), "{e}");
        // A time that overruns the point, and a time of count 2.
        let over = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("time", 12, 8)];
        let m = message(1, 1, &over, false, 16, 16, &[0; 16], true);
        let e = decode(&m, &mut PointCloud::default()).unwrap_err();
        assert!(
            e.contains("field `time` at offset 12 (8 bytes) overruns point_step 16"),
            "{e}"
        );
        // `message` writes count 1: this one by hand.
        let mut e = Encoder::new();
        e.header(12.5, "cam");
        e.u32(1);
        e.u32(1);
        e.sequence_len(4);
        for (name, off, ty, count) in [
            ("x", 0, 7, 1),
            ("y", 4, 7, 1),
            ("z", 8, 7, 1),
            ("time", 12, 7, 2),
        ] {
            e.string(name);
            e.u32(off);
            e.u8(ty);
            e.u32(count);
        }
        e.bool(false);
        e.u32(20);
        e.u32(20);
        e.sequence_len(20);
        e.raw(&[0; 20]);
        e.bool(true);
        let e = decode(e.as_bytes(), &mut PointCloud::default()).unwrap_err();
        assert!(e.contains("field `time` has count 2"), "{e}");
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
        // With times: after the label (step 20), or after x y z without labels (step 16).
        let mut timed = cloud.clone();
        timed.times = Some(vec![-0.115, 0.0625]);
        for (labels, step) in [(timed.labels.clone(), 20), (None, 16)] {
            timed.labels = labels;
            encode_cdr(&mut e, 3.25, "lidar", &timed);
            let msg = PointCloud2::parse(e.as_bytes(), Encoding::Cdr).unwrap();
            assert_eq!(msg.point_step, step);
            assert_eq!(
                msg.field("time").map(|f| (f.offset, f.datatype)),
                Some((step - 4, datatype::FLOAT32))
            );
            msg.decode_into(&mut back).unwrap();
            assert_eq!(back, timed);
        }
    }
}
