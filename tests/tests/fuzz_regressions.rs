//! The saved crash inputs of the fuzz targets (`fuzz/regressions/<target>/`),
//! each fed once to the reader its target calls, in an ordinary test.
//!
//! `scripts/fuzz --regressions` replays the same files through the libFuzzer
//! binaries (AddressSanitizer on); that needs cargo-fuzz and a second build
//! of every dependency, so the test command runs this instead and leaves
//! fuzzing itself to `scripts/fuzz` (docs/fuzzing.md). What both check: the
//! input that once crashed is now answered with an error or a value, not a
//! panic or an allocation of gigabytes. The inputs that were crashes are
//! files the readers must refuse, so this test also requires an error.

use std::path::{Path, PathBuf};

fn regressions_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/regressions")
}

/// The targets of `fuzz/fuzz_targets/`, as `scripts/fuzz` names them.
const TARGETS: [&str; 5] = ["scene", "profile", "dataset", "exr", "mesa"];

/// Feeds one saved input to the reader of `target`; `Ok(true)` when the
/// reader refused it with an error.
fn replay(target: &str, bytes: &[u8]) -> bool {
    let text = std::str::from_utf8(bytes);
    match target {
        "exr" => tofpipe_core::Frame::read_exr_bytes(bytes).is_err(),
        "scene" => match text {
            Ok(t) => match tofpipe_sim::scene::Scene::parse(t, Path::new("fuzz.toml")) {
                Ok(scene) => match tofpipe_sim::network::Network::build(&scene) {
                    Ok(net) => tofpipe_sim::trajectory::trajectory(&scene, &net).is_err(),
                    Err(_) => true,
                },
                Err(_) => true,
            },
            Err(_) => true,
        },
        "profile" => match text {
            Ok(t) => {
                let (profile, sets) = match t.split_once("\n#--set\n") {
                    Some((p, s)) => (p, s.lines().map(str::to_string).collect()),
                    None => (t, Vec::new()),
                };
                tofpipe_sim::profile::CameraProfile::parse(profile, Path::new("fuzz.toml"), &sets).is_err()
            }
            Err(_) => true,
        },
        "mesa" => match text {
            Ok(t) => tofpipe_core::mesa::parse_mesa(t, Path::new("fuzz.dat")).is_err(),
            Err(_) => true,
        },
        "dataset" => {
            let dir = tempfile::tempdir().expect("temporary folder");
            std::fs::write(dir.path().join("dataset.json"), bytes).expect("write dataset.json");
            match tofpipe_core::dataset::Dataset::open(dir.path()) {
                Ok(ds) => ds.frame(0).is_err(),
                Err(_) => true,
            }
        }
        other => panic!("fuzz/regressions/{other}: no such fuzz target (targets: {TARGETS:?})"),
    }
}

#[test]
fn saved_crash_inputs_are_refused_with_an_error() {
    let root = regressions_dir();
    let mut replayed = 0;
    for entry in std::fs::read_dir(&root).expect("fuzz/regressions") {
        let dir = entry.expect("entry").path();
        let target = dir.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        assert!(TARGETS.contains(&target.as_str()), "{}: not a fuzz target (targets: {TARGETS:?})", dir.display());
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).expect("target folder").map(|e| e.expect("entry").path()).collect();
        files.sort();
        for f in files {
            let bytes = std::fs::read(&f).expect("read input");
            assert!(replay(&target, &bytes), "{}: the {target} reader accepted an input it must refuse", f.display());
            println!("ok  {}", f.display());
            replayed += 1;
        }
    }
    // Two EXR inputs are saved (docs/fuzzing.md); fewer means the folder
    // was not found where this test looks.
    assert!(replayed >= 2, "only {replayed} saved inputs under {}", root.display());
}
