//! The MCAP reader on arbitrary bytes: it must report damage, never panic or hang.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // Half the inputs get the magic, so the fuzzer explores records rather than the first check.
    let mut bytes = Vec::with_capacity(data.len() + 8);
    if data.first().is_some_and(|b| b & 1 == 0) {
        bytes.extend_from_slice(navid_bag::reader::MAGIC);
    }
    bytes.extend_from_slice(data);
    let _ = navid_bag::reader::scan_bytes(&bytes, |_, m| {
        std::hint::black_box(m.data.len());
    });
});
