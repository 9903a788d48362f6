//! LZF decompression: the first 4 bytes are the expected size (bounded as the PCD reader bounds
//! it, by the input length times LZF's largest ratio), the rest the compressed stream.
#![no_main]
use libfuzzer_sys::fuzz_target;
use startrack::internals::io::lzf;

fuzz_target!(|data: &[u8]| {
    let Some((size, input)) = data.split_first_chunk::<4>() else {
        return;
    };
    let expected = (u32::from_le_bytes(*size) as usize).min(input.len() * lzf::MAX_RATIO);
    let mut out = Vec::new();
    if lzf::decompress_into(input, expected, &mut out).is_ok() {
        assert_eq!(out.len(), expected);
    }
});
