//! What several test files of eval share.

use std::path::{Path, PathBuf};

/// A wall at the closed end of a pipe 8 m wide (so that it fills a
/// camera's view of up to about 80 degrees at 3 m), the camera standing
/// still at each of `distances_m` in turn.
pub fn wall_scene(dir: &Path, albedo: f64, distances_m: &[f64]) -> PathBuf {
    let mut t = format!(
        "format = \"tofpipe-scene\"\nversion = 1\nname = \"wall_{albedo}\"\ndescription = \"a wall of albedo {albedo} filling the view\"\nseed = 1\n\n\
         [defaults]\ndiameter_m = 8.0\nalbedo = {albedo}\n\n\
         [[nodes]]\nid = \"entrance\"\nposition = [0.0, 0.0, 0.0]\nend = \"open\"\n\n\
         [[nodes]]\nid = \"wall\"\nposition = [6.0, 0.0, 0.0]\nend = \"closed\"\n\n\
         [[pipes]]\nid = \"room\"\nfrom = \"entrance\"\nto = \"wall\"\n\n[trajectory]\nfps = 1.0\n\n"
    );
    for d in distances_m {
        t += &format!("[[trajectory.poses]]\nposition = [{}, 0.0, 0.0]\nlook_at = [6.0, 0.0, 0.0]\n\n", 6.0 - d);
    }
    let p = dir.join(format!("wall_{albedo}.toml"));
    std::fs::write(&p, t).unwrap();
    p
}
