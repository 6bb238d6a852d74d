//! The `dataset.json` reader: the input is written to `DIR/dataset.json`
//! (one directory per process, under /dev/shm when present, or under
//! `$TOFPIPE_FUZZ_TMP`), then `Dataset::open(DIR)` and, if it opens, the
//! camera and frame 0. `DIR/frames/000000.exr` holds a small valid frame,
//! so a `file` entry naming it is read for real; other names give errors.

#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;
use std::sync::OnceLock;
use tofpipe_core::dataset::Dataset;
use tofpipe_core::frame::Frame;

fn dir() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let base = std::env::var_os("TOFPIPE_FUZZ_TMP").map(PathBuf::from).unwrap_or_else(|| {
            let shm = PathBuf::from("/dev/shm");
            if shm.is_dir() { shm } else { std::env::temp_dir() }
        });
        let dir = base.join(format!("tofpipe-fuzz-dataset-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("frames")).expect("create the fuzz directory");
        let mut frame = Frame::new(4, 3);
        frame.insert("range", (0..12).map(|i| 1.0 + i as f32 * 0.1).collect()).expect("12 values");
        frame.insert("amplitude", vec![100.0; 12]).expect("12 values");
        frame.write_exr(&dir.join("frames/000000.exr")).expect("write the frame of the fuzz directory");
        dir
    })
}

fuzz_target!(|data: &[u8]| {
    let dir = dir();
    std::fs::write(dir.join("dataset.json"), data).expect("write dataset.json");
    let Ok(ds) = Dataset::open(dir) else { return };
    let _ = ds.camera().validate();
    let _ = ds.frame(0);
});
