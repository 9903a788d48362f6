//! LZF decompression (liblzf's format, as PCL's `binary_compressed` PCD data uses it).
//!
//! Takes compressed bytes and the exact decompressed size; gives the decompressed bytes or says where
//! the stream is corrupt. Every read and back reference is bounds-checked, and the output never grows
//! beyond the size the caller allowed.

/// The largest decompressed/compressed size ratio LZF can reach: a 3-byte back reference expands to at
/// most 264 bytes (7 + 255 + 2), so 88 output bytes per input byte.
pub const MAX_RATIO: usize = 88;

/// Why an LZF stream cannot be decompressed, with the offset in the compressed input.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LzfError {
    #[error("compressed byte {at}: {what}")]
    Corrupt { at: usize, what: &'static str },
    #[error("decompressed to {got} bytes, expected {expected}")]
    WrongSize { got: usize, expected: usize },
}

/// Decompresses `input` into `out` (cleared first), which must come out exactly `expected_len` long.
///
/// The caller bounds `expected_len` (e.g. by `input.len() * MAX_RATIO`) before calling: this function
/// reserves that much.
pub fn decompress_into(
    input: &[u8],
    expected_len: usize,
    out: &mut Vec<u8>,
) -> Result<(), LzfError> {
    out.clear();
    out.reserve_exact(expected_len);
    let mut ip = 0;
    while ip < input.len() {
        let ctrl = usize::from(input[ip]);
        ip += 1;
        if ctrl < 32 {
            // A literal run of ctrl + 1 bytes.
            let len = ctrl + 1;
            let Some(run) = input.get(ip..ip + len) else {
                return Err(LzfError::Corrupt {
                    at: ip - 1,
                    what: "literal run past the end of the input",
                });
            };
            if out.len() + len > expected_len {
                return Err(LzfError::Corrupt {
                    at: ip - 1,
                    what: "literal run past the declared decompressed size",
                });
            }
            out.extend_from_slice(run);
            ip += len;
        } else {
            // A back reference: length in the top 3 bits (7 = extended by one byte), distance in 13 bits.
            let at = ip - 1;
            let mut len = ctrl >> 5;
            if len == 7 {
                let Some(&extra) = input.get(ip) else {
                    return Err(LzfError::Corrupt {
                        at,
                        what: "back reference length past the end of the input",
                    });
                };
                len += usize::from(extra);
                ip += 1;
            }
            let Some(&low) = input.get(ip) else {
                return Err(LzfError::Corrupt {
                    at,
                    what: "back reference distance past the end of the input",
                });
            };
            ip += 1;
            len += 2;
            let distance = ((ctrl & 0x1f) << 8) + usize::from(low) + 1;
            if distance > out.len() {
                return Err(LzfError::Corrupt {
                    at,
                    what: "back reference before the start of the output",
                });
            }
            if out.len() + len > expected_len {
                return Err(LzfError::Corrupt {
                    at,
                    what: "back reference past the declared decompressed size",
                });
            }
            let start = out.len() - distance;
            // An overlapping reference repeats the last `distance` bytes: copy from `start` in
            // chunks that keep the copied length a multiple of `distance` (d, 2d, 4d, ...).
            let mut copied = 0;
            while copied < len {
                let chunk = (len - copied).min(distance + copied);
                out.extend_from_within(start..start + chunk);
                copied += chunk;
            }
        }
    }
    if out.len() != expected_len {
        return Err(LzfError::WrongSize {
            got: out.len(),
            expected: expected_len,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decompress(input: &[u8], expected_len: usize) -> Result<Vec<u8>, LzfError> {
        let mut out = Vec::new();
        decompress_into(input, expected_len, &mut out).map(|()| out)
    }

    #[test]
    fn empty_input_gives_empty_output() {
        assert_eq!(decompress(&[], 0), Ok(vec![]));
        assert_eq!(
            decompress(&[], 3),
            Err(LzfError::WrongSize {
                got: 0,
                expected: 3
            })
        );
    }

    #[test]
    fn literal_then_overlapping_back_reference() {
        // "ab" literal, then a reference of length 4 (ctrl len 2 -> 2 + 2) at distance 2: "abab".
        let input = [1, b'a', b'b', (2 << 5), 1];
        assert_eq!(decompress(&input, 6), Ok(b"ababab".to_vec()));
    }

    #[test]
    fn extended_length_back_reference() {
        // "x", then len 7 + 10 + 2 = 19 at distance 1: twenty x.
        let input = [0, b'x', (7 << 5), 10, 0];
        assert_eq!(decompress(&input, 20), Ok(vec![b'x'; 20]));
    }

    #[test]
    fn corrupt_streams_are_errors() {
        // Literal run longer than the input.
        assert!(matches!(
            decompress(&[5, 1, 2], 6),
            Err(LzfError::Corrupt { at: 0, .. })
        ));
        // Back reference with no output before it.
        assert!(matches!(
            decompress(&[(1 << 5), 0], 3),
            Err(LzfError::Corrupt { at: 0, .. })
        ));
        // Back reference missing its distance byte.
        assert!(matches!(
            decompress(&[0, b'a', (1 << 5)], 4),
            Err(LzfError::Corrupt { at: 2, .. })
        ));
        // Output longer than declared.
        assert!(matches!(
            decompress(&[2, 1, 2, 3], 2),
            Err(LzfError::Corrupt { at: 0, .. })
        ));
    }
}
