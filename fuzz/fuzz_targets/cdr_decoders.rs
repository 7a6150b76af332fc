//! Every CDR decoder of navid_msgs on arbitrary bytes: errors are fine, panics are not.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for (name, _) in navid_msgs::KNOWN_TYPES {
        let _ = navid_msgs::dynamic::decode_to_json(name, data);
    }
});
