#![allow(dead_code)]
//! Helpers shared by the end-to-end tests.

use std::path::PathBuf;
use tofpipe_sim::profile::CameraProfile;
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

pub fn scene_path(name: &str) -> PathBuf {
    root().join("scenes").join(format!("{name}.toml"))
}

pub fn renderer(name: &str, camera: &str, sets: &[&str]) -> Renderer {
    let scene = Scene::load(&scene_path(name)).expect("scene parses");
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Renderer::new(&scene, CameraProfile::load(camera, &sets).expect("profile")).expect("renderer")
}

pub fn renderer_from_text(text: &str, camera: &str) -> Renderer {
    let scene = Scene::parse(text, std::path::Path::new("inline.toml")).expect("scene parses");
    Renderer::new(&scene, CameraProfile::load(camera, &[]).expect("profile")).expect("renderer")
}
