//! Message serialization: a bounds-checked decoder for OMG CDR (ROS 2, little or big endian, with
//! alignment) and for the ROS 1 wire format (little endian, packed), and a CDR little-endian encoder.
//!
//! Takes the bytes of one serialized message; gives its primitive fields in order. CDR follows OMG
//! "Common Object Request Broker Architecture" §15.3 (XCDR1 as ROS 2 writes it): a 4-byte encapsulation
//! header (`00 01` little endian, `00 00` big endian, two option bytes), then each primitive aligned to
//! its size relative to the end of that header. ROS 1 serialization (wiki.ros.org/roscpp/Overview/
//! MessagesSerializationAndAdaptingTypes) is little endian without alignment; strings carry a `u32`
//! length without a terminating NUL. Every read checks the remaining length first: a hostile length
//! field is an error, never an allocation.

/// A decoding failure at a byte offset of the message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("byte {at}: {what}")]
pub struct DecodeError {
    /// Byte offset in the serialized message.
    pub at: usize,
    /// What was expected.
    pub what: String,
}

/// Which wire format a message uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// ROS 2 CDR, with its encapsulation header.
    Cdr,
    /// ROS 1 serialization.
    Ros1,
}

/// Reads primitives in order from one serialized message.
#[derive(Debug, Clone)]
pub struct Decoder<'a> {
    data: &'a [u8],
    pos: usize,
    /// Where alignment counts from (after the CDR encapsulation header).
    origin: usize,
    big_endian: bool,
    aligned: bool,
    /// CDR strings end with a NUL counted in their length; ROS 1 strings do not.
    nul_terminated: bool,
}

impl<'a> Decoder<'a> {
    /// A decoder of `data` in `encoding` (reading the CDR encapsulation header).
    pub fn new(data: &'a [u8], encoding: Encoding) -> Result<Self, DecodeError> {
        match encoding {
            Encoding::Cdr => Self::cdr(data),
            Encoding::Ros1 => Ok(Self::ros1(data)),
        }
    }

    /// A CDR decoder; reads the 4-byte encapsulation header.
    pub fn cdr(data: &'a [u8]) -> Result<Self, DecodeError> {
        let Some(header) = data.get(..4) else {
            return Err(DecodeError {
                at: 0,
                what: format!(
                    "{} bytes: too short for the CDR encapsulation header",
                    data.len()
                ),
            });
        };
        let big_endian = match (header[0], header[1]) {
            (0, 0) | (0, 2) => true,
            (0, 1) | (0, 3) => false,
            (a, b) => {
                return Err(DecodeError {
                    at: 0,
                    what: format!("CDR encapsulation kind {a:#04x}{b:02x} is not plain CDR"),
                });
            }
        };
        Ok(Self {
            data,
            pos: 4,
            origin: 4,
            big_endian,
            aligned: true,
            nul_terminated: true,
        })
    }

    /// A ROS 1 decoder.
    pub fn ros1(data: &'a [u8]) -> Self {
        Self {
            data,
            pos: 0,
            origin: 0,
            big_endian: false,
            aligned: false,
            nul_terminated: false,
        }
    }

    /// The current byte offset.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes left after the current position.
    pub fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }

    fn error(&self, what: impl Into<String>) -> DecodeError {
        DecodeError {
            at: self.pos,
            what: what.into(),
        }
    }

    fn align(&mut self, size: usize) -> Result<(), DecodeError> {
        if self.aligned && size > 1 {
            let rel = self.pos - self.origin;
            let pad = (size - rel % size) % size;
            if pad > self.remaining() {
                return Err(self.error("message ends inside alignment padding"));
            }
            self.pos += pad;
        }
        Ok(())
    }

    /// The next `n` raw bytes.
    pub fn bytes(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(self.error(format!(
                "{n} bytes needed, {} left in the message",
                self.remaining()
            )));
        }
        let out = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(out)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        self.align(N)?;
        let b = self.bytes(N)?;
        let mut out = [0u8; N];
        out.copy_from_slice(b);
        if self.big_endian {
            out.reverse();
        }
        Ok(out)
    }

    pub fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.bytes(1)?[0])
    }

    pub fn bool(&mut self) -> Result<bool, DecodeError> {
        Ok(self.u8()? != 0)
    }

    pub fn u16(&mut self) -> Result<u16, DecodeError> {
        Ok(u16::from_le_bytes(self.array()?))
    }

    pub fn u32(&mut self) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.array()?))
    }

    pub fn i32(&mut self) -> Result<i32, DecodeError> {
        Ok(i32::from_le_bytes(self.array()?))
    }

    pub fn u64(&mut self) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.array()?))
    }

    pub fn f32(&mut self) -> Result<f32, DecodeError> {
        Ok(f32::from_le_bytes(self.array()?))
    }

    pub fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.array()?))
    }

    /// A sequence length, checked against the bytes left (each element takes at least
    /// `min_element_bytes`).
    pub fn sequence_len(&mut self, min_element_bytes: usize) -> Result<usize, DecodeError> {
        let at = self.pos;
        let n = self.u32()? as usize;
        if n.saturating_mul(min_element_bytes.max(1)) > self.remaining() {
            return Err(DecodeError {
                at,
                what: format!(
                    "sequence of {n} elements does not fit in the {} bytes left",
                    self.remaining()
                ),
            });
        }
        Ok(n)
    }

    /// A `uint8[]` / `byte[]` sequence, borrowed.
    pub fn byte_sequence(&mut self) -> Result<&'a [u8], DecodeError> {
        let n = self.sequence_len(1)?;
        self.bytes(n)
    }

    /// A string (UTF-8 checked), borrowed.
    pub fn string(&mut self) -> Result<&'a str, DecodeError> {
        let at = self.pos;
        let n = self.sequence_len(1)?;
        let mut b = self.bytes(n)?;
        if self.nul_terminated {
            // rosbag2 writers end strings with NUL; tolerate a missing one (length 0 strings).
            if let Some((&0, rest)) = b.split_last() {
                b = rest;
            }
        }
        std::str::from_utf8(b).map_err(|_| DecodeError {
            at,
            what: "string is not UTF-8".into(),
        })
    }

    /// A ROS `builtin_interfaces/Time` (CDR: `int32 sec, uint32 nanosec`; ROS 1: `uint32, uint32`) in
    /// nanoseconds since the epoch.
    pub fn time_ns(&mut self) -> Result<i64, DecodeError> {
        let sec = if self.aligned {
            i64::from(self.i32()?)
        } else {
            i64::from(self.u32()?)
        };
        let nsec = i64::from(self.u32()?);
        Ok(sec * 1_000_000_000 + nsec)
    }

    /// A `std_msgs/Header`: (stamp in ns, frame_id). ROS 1 headers start with a `uint32 seq`.
    pub fn header(&mut self) -> Result<(i64, &'a str), DecodeError> {
        if !self.aligned {
            self.u32()?;
        }
        let stamp_ns = self.time_ns()?;
        let frame_id = self.string()?;
        Ok((stamp_ns, frame_id))
    }
}

/// Writes a CDR little-endian message (encapsulation `00 01 00 00`) into a reusable buffer.
#[derive(Debug, Default)]
pub struct Encoder {
    buf: Vec<u8>,
}

impl Encoder {
    /// An encoder whose buffer is cleared and holds the encapsulation header.
    pub fn new() -> Self {
        let mut e = Self::default();
        e.reset();
        e
    }

    /// Clears the buffer for the next message, keeping its allocation.
    pub fn reset(&mut self) {
        self.buf.clear();
        self.buf.extend_from_slice(&[0, 1, 0, 0]);
    }

    /// The encoded bytes so far.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf
    }

    fn align(&mut self, size: usize) {
        let rel = self.buf.len() - 4;
        let pad = (size - rel % size) % size;
        self.buf.extend(std::iter::repeat_n(0u8, pad));
    }

    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A string with its length (counting the terminating NUL) and the NUL.
    pub fn string(&mut self, s: &str) {
        self.u32(len_u32(s.len() + 1));
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// A sequence length.
    pub fn sequence_len(&mut self, n: usize) {
        self.u32(len_u32(n));
    }

    /// Raw bytes appended with no alignment (the body of a `uint8[]`).
    pub fn raw(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// Reserves room for `additional` more bytes.
    pub fn reserve(&mut self, additional: usize) {
        self.buf.reserve(additional);
    }

    /// A `builtin_interfaces/Time` from seconds (floor to whole seconds, nanoseconds in [0, 1e9)).
    pub fn time_s(&mut self, stamp_s: f64) {
        let (sec, nanosec) = split_stamp(stamp_s);
        self.i32(sec);
        self.u32(nanosec);
    }

    /// A `std_msgs/Header`.
    pub fn header(&mut self, stamp_s: f64, frame_id: &str) {
        self.time_s(stamp_s);
        self.string(frame_id);
    }
}

/// Seconds split into ROS (sec, nanosec), saturating outside the `int32` range.
pub fn split_stamp(stamp_s: f64) -> (i32, u32) {
    if !stamp_s.is_finite() {
        return (0, 0);
    }
    let total_ns = (stamp_s * 1e9).round();
    let sec = (total_ns / 1e9).floor();
    let nanosec = (total_ns - sec * 1e9).clamp(0.0, 999_999_999.0);
    (
        sec.clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32,
        nanosec as u32,
    )
}

fn len_u32(n: usize) -> u32 {
    u32::try_from(n).expect("a message field longer than 4 GiB cannot be serialized")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_and_short_inputs_are_errors() {
        assert!(Decoder::cdr(&[]).is_err());
        assert!(Decoder::cdr(&[0, 1]).is_err());
        let mut d = Decoder::cdr(&[0, 1, 0, 0]).unwrap();
        assert_eq!(d.u32().unwrap_err().at, 4);
        assert!(Decoder::cdr(&[7, 7, 0, 0]).is_err());
    }

    #[test]
    fn round_trip_with_alignment() {
        let mut e = Encoder::new();
        e.u8(7);
        e.f64(1.5);
        e.string("lidar");
        e.u32(42);
        e.bool(true);
        e.f32(-2.25);
        let bytes = e.as_bytes().to_vec();
        // u8 at 4, pad to 8 (rel 4 -> 8), f64 at 12.
        assert_eq!(bytes[4], 7);
        assert_eq!(&bytes[12..20], &1.5f64.to_le_bytes());
        let mut d = Decoder::cdr(&bytes).unwrap();
        assert_eq!(d.u8().unwrap(), 7);
        assert_eq!(d.f64().unwrap(), 1.5);
        assert_eq!(d.string().unwrap(), "lidar");
        assert_eq!(d.u32().unwrap(), 42);
        assert!(d.bool().unwrap());
        assert_eq!(d.f32().unwrap(), -2.25);
        assert_eq!(d.remaining(), 0);
    }

    #[test]
    fn big_endian_reads() {
        let bytes = [0, 0, 0, 0, 0, 0, 0, 5, 0x3f, 0x80, 0, 0];
        let mut d = Decoder::cdr(&bytes).unwrap();
        assert_eq!(d.u32().unwrap(), 5);
        assert_eq!(d.f32().unwrap(), 1.0);
    }

    #[test]
    fn hostile_sequence_length_is_an_error() {
        let mut bytes = vec![0, 1, 0, 0];
        bytes.extend_from_slice(&u32::MAX.to_le_bytes());
        let mut d = Decoder::cdr(&bytes).unwrap();
        let err = d.byte_sequence().unwrap_err();
        assert_eq!(err.at, 4);
        assert!(err.what.contains("4294967295"));
    }

    #[test]
    fn ros1_header_and_string() {
        let mut b = Vec::new();
        b.extend_from_slice(&9u32.to_le_bytes()); // seq
        b.extend_from_slice(&3u32.to_le_bytes()); // secs
        b.extend_from_slice(&500u32.to_le_bytes()); // nsecs
        b.extend_from_slice(&2u32.to_le_bytes());
        b.extend_from_slice(b"ab");
        let mut d = Decoder::ros1(&b);
        assert_eq!(d.header().unwrap(), (3_000_000_500, "ab"));
    }

    #[test]
    fn stamps_split_exactly() {
        assert_eq!(split_stamp(1.5), (1, 500_000_000));
        assert_eq!(split_stamp(-0.25), (-1, 750_000_000));
        assert_eq!(split_stamp(f64::NAN), (0, 0));
    }
}
