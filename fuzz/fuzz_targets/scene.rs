//! Scene files: `Scene::parse`, then, for a scene that parses, the network
//! and the camera trajectory built from it (no rendering). Inputs that are
//! not UTF-8 are skipped.

#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;
use tofpipe_sim::network::Network;
use tofpipe_sim::scene::Scene;
use tofpipe_sim::trajectory::trajectory;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(scene) = Scene::parse(text, Path::new("fuzz.toml")) else { return };
    let Ok(net) = Network::build(&scene) else { return };
    let _ = trajectory(&scene, &net);
});
