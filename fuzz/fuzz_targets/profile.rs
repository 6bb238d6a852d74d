//! Camera profiles: `CameraProfile::parse` with `--set` overrides. The input
//! up to a line `#--set` is the profile text; each later line is one
//! `key=value` override. Inputs that are not UTF-8 are skipped.

#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;
use tofpipe_sim::profile::CameraProfile;

fuzz_target!(|data: &[u8]| {
    let Ok(input) = std::str::from_utf8(data) else { return };
    let (text, sets) = split(input);
    let _ = CameraProfile::parse(text, Path::new("fuzz.toml"), &sets);
});

/// Splits the input at its first line that is exactly `#--set`.
fn split(input: &str) -> (&str, Vec<String>) {
    let mut start = 0;
    for line in input.split_inclusive('\n') {
        if line.trim_end_matches(['\n', '\r']) == "#--set" {
            let sets = input[start + line.len()..].lines().map(str::to_string).collect();
            return (&input[..start], sets);
        }
        start += line.len();
    }
    (input, Vec::new())
}
