//! MESA SwissRanger text exports: `parse_mesa`, then, for a frame that
//! parses, `estimate_camera` and `pixel_rays`. Inputs that are not UTF-8 are
//! skipped.

#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;
use tofpipe_core::mesa::{estimate_camera, parse_mesa, pixel_rays};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(frame) = parse_mesa(text, Path::new("fuzz.dat")) else { return };
    let _ = estimate_camera(&frame);
    let _ = pixel_rays(&frame);
});
