//! The protobuf wire format (protobuf.dev/programming-guides/encoding): a bounds-checked reader of
//! one message's fields, for the hand-written `.bfpc` decoder (no `protoc` on these machines).
//!
//! Takes a message's bytes; gives (field number, value) pairs in order. Varints are at most 10
//! bytes; every length is checked against the bytes left. Groups (wire types 3, 4) are refused: the
//! Blickfeld messages do not use them.

/// A protobuf wire value.
#[derive(Debug, Clone, Copy)]
pub enum Value<'a> {
    Varint(u64),
    /// A 64-bit fixed field (unused by these messages; its value is skipped).
    Fixed64,
    Bytes(&'a [u8]),
    Fixed32(u32),
}

/// Reads the fields of one protobuf message.
pub struct Wire<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Wire<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }

    fn varint(&mut self) -> Result<u64, String> {
        let mut v = 0u64;
        for i in 0..10 {
            let b = *self
                .buf
                .get(self.pos)
                .ok_or("message ends inside a varint")?;
            self.pos += 1;
            v |= u64::from(b & 0x7f) << (7 * i);
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("varint longer than 10 bytes".into())
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| {
                format!(
                    "field of {n} bytes overruns the message ({} bytes left)",
                    self.buf.len() - self.pos
                )
            })?;
        let out = &self.buf[self.pos..end];
        self.pos = end;
        Ok(out)
    }

    /// The next (field number, value), `None` at the end of the message.
    pub fn next_field(&mut self) -> Result<Option<(u64, Value<'a>)>, String> {
        if self.pos >= self.buf.len() {
            return Ok(None);
        }
        let key = self.varint()?;
        let (field, wire) = (key >> 3, key & 7);
        let v = match wire {
            0 => Value::Varint(self.varint()?),
            1 => {
                self.take(8)?;
                Value::Fixed64
            }
            2 => {
                let n = self.varint()?;
                let n = usize::try_from(n).map_err(|_| format!("length {n} too large"))?;
                Value::Bytes(self.take(n)?)
            }
            5 => {
                let b = self.take(4)?;
                Value::Fixed32(u32::from_le_bytes(b.try_into().expect("4 bytes taken")))
            }
            w => {
                return Err(format!(
                    "field {field}: wire type {w} is not used by these messages"
                ));
            }
        };
        Ok(Some((field, v)))
    }
}

pub fn float(v: Value) -> Result<f32, String> {
    match v {
        Value::Fixed32(b) => Ok(f32::from_bits(b)),
        other => Err(format!("expected a float, found {other:?}")),
    }
}

pub fn varint(v: Value) -> Result<u64, String> {
    match v {
        Value::Varint(n) => Ok(n),
        other => Err(format!("expected a varint, found {other:?}")),
    }
}

pub fn bytes(v: Value<'_>) -> Result<&[u8], String> {
    match v {
        Value::Bytes(b) => Ok(b),
        other => Err(format!(
            "expected a length-delimited field, found {other:?}"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hostile_lengths_are_errors() {
        let mut w = Wire::new(&[0x12, 0xff, 0xff, 0xff, 0xff, 0x0f]);
        assert!(w.next_field().is_err());
        let mut w = Wire::new(&[0x80; 11]);
        assert!(w.next_field().is_err());
    }
}
