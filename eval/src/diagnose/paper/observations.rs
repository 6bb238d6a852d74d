//! The pipe-navigation paper's measurements of its SR3000, each with the
//! way it is computed from a simulation. One entry of [`OBSERVATIONS`] is
//! one observation: what it is, where the paper reports it, its measured
//! value, and the scenes it needs; [`compute`] turns the runs of those
//! scenes into the simulated value.

use super::runs::SceneRun;
use crate::error::Result;
use serde::Serialize;
use std::collections::BTreeMap;
use tofpipe_core::recording::FrameSource;

/// A scene the observations render: its key (and file stem) and text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SceneKey {
    /// `scenes/straight.toml`: one frame at the open end of a 3 m pipe.
    Straight,
    /// `scenes/y_junction.toml`, `scenes/t_junction.toml`: landmarks.
    YJunction,
    TJunction,
    /// `scenes/obstacle_{box,small,blocking}.toml`: obstacles.
    ObstacleBox,
    ObstacleSmall,
    ObstacleBlocking,
    /// `scenes/obstacle_bright.toml`: a small bright object (Figure 9).
    ObstacleBright,
}

impl SceneKey {
    /// The scene file's stem.
    pub fn stem(self) -> &'static str {
        match self {
            SceneKey::Straight => "straight",
            SceneKey::YJunction => "y_junction",
            SceneKey::TJunction => "t_junction",
            SceneKey::ObstacleBox => "obstacle_box",
            SceneKey::ObstacleSmall => "obstacle_small",
            SceneKey::ObstacleBlocking => "obstacle_blocking",
            SceneKey::ObstacleBright => "obstacle_bright",
        }
    }

    /// The scene's text, built into the binary so that the command runs
    /// anywhere.
    pub fn text(self) -> &'static str {
        match self {
            SceneKey::Straight => include_str!("../../../../scenes/straight.toml"),
            SceneKey::YJunction => include_str!("../../../../scenes/y_junction.toml"),
            SceneKey::TJunction => include_str!("../../../../scenes/t_junction.toml"),
            SceneKey::ObstacleBox => include_str!("../../../../scenes/obstacle_box.toml"),
            SceneKey::ObstacleSmall => include_str!("../../../../scenes/obstacle_small.toml"),
            SceneKey::ObstacleBlocking => include_str!("../../../../scenes/obstacle_blocking.toml"),
            SceneKey::ObstacleBright => include_str!("../../../../scenes/obstacle_bright.toml"),
        }
    }
}

/// What the paper measured, and when the simulation reproduces it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Target {
    /// A value: reproduced within `relative` of it (the 20 %).
    Value { value: f64, relative: f64 },
    /// Only the sign is reported ("narrows slightly with range"):
    /// reproduced when the simulated value has it and is at least
    /// `at_least` in magnitude.
    Sign { positive: bool, at_least: f64 },
    /// An upper bound ("an error less than 5 mm"): reproduced at or below it.
    Below { limit: f64 },
}

impl Target {
    /// The measured value as the tables print it.
    pub fn describe(&self, unit: &str) -> String {
        match *self {
            Target::Value { value, .. } => format!("{} {unit}", fmt(value)),
            Target::Sign { positive, .. } => (if positive { "> 0" } else { "< 0" }).into(),
            Target::Below { limit } => format!("< {} {unit}", fmt(limit)),
        }
    }

    /// Whether `sim` reproduces it.
    pub fn reproduced(&self, sim: f64) -> bool {
        match *self {
            Target::Value { value, relative } => ((sim - value) / value).abs() <= relative,
            Target::Sign { positive, at_least } => {
                if positive {
                    sim >= at_least
                } else {
                    sim <= -at_least
                }
            }
            Target::Below { limit } => sim <= limit,
        }
    }

    /// The fit's cost of `sim`: the squared error in units of the
    /// tolerance (a sign target: 0 when reproduced, else the shortfall in
    /// units of `at_least`, plus one).
    pub fn cost(&self, sim: f64) -> f64 {
        match *self {
            Target::Value { value, relative } => ((sim - value) / (relative * value)).powi(2),
            Target::Sign { positive, at_least } => {
                let s = if positive { sim } else { -sim };
                if s >= at_least { 0.0 } else { 1.0 + ((at_least - s) / at_least).powi(2) }
            }
            Target::Below { limit } => {
                if sim <= limit {
                    0.0
                } else {
                    1.0 + ((sim - limit) / limit).powi(2)
                }
            }
        }
    }
}

/// Numbers as the tables print them: 3 significant digits.
pub fn fmt(v: f64) -> String {
    if !v.is_finite() {
        return "n/a".into();
    }
    let a = v.abs();
    if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

/// One observation of the paper.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Observation {
    /// Its key in `paper.json`.
    pub key: &'static str,
    /// What it is, in a line.
    pub what: &'static str,
    /// Where the paper reports it.
    pub source: &'static str,
    pub unit: &'static str,
    pub target: Target,
    /// The scenes it is computed from.
    pub scenes: &'static [SceneKey],
    /// How the simulated value is computed (docs, report).
    pub how: &'static str,
}

/// Key of the apparent diameter (the cheap observations the fit uses).
pub const DIAMETER: &str = "apparent_diameter_m";

/// The observations, in the order of the paper.
pub const OBSERVATIONS: [Observation; 7] = [
    Observation {
        key: DIAMETER,
        what: "apparent diameter of the 40 cm pipe",
        source: "section 5.1.1, Figure 7: \"the measurements indicate a pipeline diameter of 60 cm\"",
        unit: "m",
        target: Target::Value { value: 0.60, relative: 0.2 },
        scenes: &[SceneKey::Straight],
        how: "2 r(0), r(0) the radius at the camera of the cone that `navigate` fits to the straight pipe's frame",
    },
    Observation {
        key: "cone_steepness",
        what: "the point cloud narrows with range (cone, not cylinder)",
        source: "section 5.1.1: \"the data initially narrows slightly with increasing range\", conic up to 1.25 m",
        unit: "m/m",
        target: Target::Sign { positive: false, at_least: 0.005 },
        scenes: &[SceneKey::Straight],
        how: "the fitted cone's steepness k = dr/dh on the straight pipe's frame; reproduced when k <= -0.005 (a radius 5 mm smaller 1 m ahead)",
    },
    Observation {
        key: "density_falloff_m",
        what: "distance beyond which the density of range points falls sharply",
        source: "Figure 7: \"the density of range measurements decreases markedly at a distance of 1.5 meters\"",
        unit: "m",
        target: Target::Value { value: 1.5, relative: 0.2 },
        scenes: &[SceneKey::Straight],
        how: "in the straight pipe's frame, the wall pixels in 0.1 m bins of their true distance along the axis; the first bin (from 0.5 m) where fewer than half pass the navigation's amplitude gate (500 counts)",
    },
    Observation {
        key: "bright_object_steepening",
        what: "the cone steepens as the camera approaches a small bright object",
        source: "section 5.1.3, Figure 9: rho(1 m) / rho(0) falls as the object comes nearer",
        unit: "1/m",
        target: Target::Sign { positive: true, at_least: 0.005 },
        scenes: &[SceneKey::ObstacleBright],
        how: "rho(1 m) / rho(0) = 1 + k / r of each frame's fitted cone, regressed on the object's true distance over 0.7-2.5 m; the slope (positive: steeper when nearer)",
    },
    Observation {
        key: "landmark_speed_deviation_pct",
        what: "approach speed from tracked landmarks, against the true speed",
        source: "section 5.2, Table 1: over-estimated by 30 % on average (std 16 %)",
        unit: "%",
        target: Target::Value { value: 30.0, relative: 0.2 },
        scenes: &[SceneKey::YJunction, SceneKey::TJunction],
        how: "the speed deviation (`tofpipe score`, tracks) of each opening's longest confirmed track, averaged over the Y junction's and the T junction's openings",
    },
    Observation {
        key: "obstacle_speed_deviation_pct",
        what: "approach speed from the tracked obstacle, against the true speed",
        source: "section 5.3, Table 2: under-estimated by 14 % on average (std 11 %)",
        unit: "%",
        target: Target::Value { value: -14.0, relative: 0.2 },
        scenes: &[SceneKey::ObstacleBox, SceneKey::ObstacleSmall, SceneKey::ObstacleBlocking],
        how: "the speed deviation (`tofpipe score`, obstacles.tracks) of the obstacle's longest track, averaged over the box, the small box and the blocking plate",
    },
    Observation {
        key: "view_lost_m",
        what: "distance below which the along-axis view (and the obstacle) is lost",
        source: "section 5.3: \"the obstacle disappears from the graph when it gets 0.6-0.7 meter the camera\"",
        unit: "m",
        target: Target::Value { value: 0.65, relative: 0.2 },
        scenes: &[SceneKey::ObstacleBox, SceneKey::ObstacleSmall, SceneKey::ObstacleBlocking],
        how: "per obstacle scene, the obstacle's true distance in the last frame of its longest track (where it leaves the paper's Figure 13); the mean over the three",
    },
];

/// The scenes that the observations `keys` need, each once, in order.
pub fn scenes_of(keys: &[&str]) -> Vec<SceneKey> {
    let mut s: Vec<SceneKey> = OBSERVATIONS.iter().filter(|o| keys.contains(&o.key)).flat_map(|o| o.scenes.iter().copied()).collect();
    s.sort();
    s.dedup();
    s
}

/// The simulated value of `obs` from the runs of its scenes; `None` when
/// the runs do not give one (no track, no cone fit), with the reason.
pub fn compute(obs: &Observation, runs: &BTreeMap<SceneKey, SceneRun>) -> Result<std::result::Result<f64, String>> {
    let get = |k: SceneKey| runs.get(&k).ok_or_else(|| format!("scene {} was not run", k.stem()));
    let value = match obs.key {
        DIAMETER => get(SceneKey::Straight).and_then(|r| r.first_cone().map(|(r0, _)| 2.0 * r0)),
        "cone_steepness" => get(SceneKey::Straight).and_then(|r| r.first_cone().map(|(_, k)| k)),
        "density_falloff_m" => match get(SceneKey::Straight) {
            Ok(r) => return density_falloff(r),
            Err(e) => Err(e),
        },
        "bright_object_steepening" => get(SceneKey::ObstacleBright).and_then(steepening_slope),
        "landmark_speed_deviation_pct" => {
            mean_of(obs.scenes.iter().map(|&k| get(k).map(|r| r.landmark_deviations())), "no confirmed landmark track matched the truth")
        }
        "obstacle_speed_deviation_pct" => {
            mean_of(obs.scenes.iter().map(|&k| get(k).map(|r| r.obstacle_deviations())), "no obstacle track matched the obstacle")
        }
        "view_lost_m" => {
            mean_of(obs.scenes.iter().map(|&k| get(k).map(|r| r.view_lost_m().into_iter().collect())), "the view was never lost for good")
        }
        other => Err(format!("no computation for observation {other}")),
    };
    Ok(value)
}

fn mean_of(parts: impl Iterator<Item = std::result::Result<Vec<f64>, String>>, none: &str) -> std::result::Result<f64, String> {
    let mut all = Vec::new();
    for p in parts {
        all.extend(p?);
    }
    if all.is_empty() { Err(none.into()) } else { Ok(all.iter().sum::<f64>() / all.len() as f64) }
}

/// Figure 9's slope: `1 + k / r` of each cone against the object's true
/// distance, least squares over 0.7-2.5 m.
fn steepening_slope(r: &SceneRun) -> std::result::Result<f64, String> {
    let pts: Vec<(f64, f64)> = r
        .cones()
        .into_iter()
        .filter_map(|(i, r0, k)| {
            let d = r.obstacle_distance(i)?;
            ((0.7..=2.5).contains(&d) && r0 > 0.0).then(|| (d, 1.0 + k / r0))
        })
        .collect();
    if pts.len() < 5 {
        return Err(format!("only {} frames with a cone fit between 0.7 and 2.5 m", pts.len()));
    }
    tofpipe_core::track::regression_slope(pts.iter().copied()).ok_or_else(|| "the object's distances do not vary".into())
}

/// The density fall-off of the straight pipe's first frame (see
/// [`OBSERVATIONS`]).
fn density_falloff(r: &SceneRun) -> Result<std::result::Result<f64, String>> {
    const BIN_M: f64 = 0.1;
    let ds = &r.dataset;
    let Some(path) = ds.frame_path(0) else { return Ok(Err("the dataset has no frame".into())) };
    let frame = tofpipe_core::frame::Frame::read_exr(&path)?;
    let (amp, range, truth) = (frame.channel("amplitude")?, frame.channel("range")?, frame.channel("gt.range")?);
    let cam = ds.camera();
    let gate = ds.default_config().gating.min_amplitude();
    // The wall only: the end cap (3 m ahead) is left out by distance.
    let bins = 28;
    let (mut n, mut pass) = (vec![0usize; bins], vec![0usize; bins]);
    for (i, &t) in truth.iter().enumerate() {
        if !(t.is_finite() && t > 0.0) {
            continue;
        }
        let h = t as f64 * cam.pixel_ray(i % frame.width, i / frame.width).z;
        let b = (h / BIN_M).floor();
        if !(0.0..bins as f64).contains(&b) {
            continue;
        }
        let b = b as usize;
        n[b] += 1;
        pass[b] += (amp[i].is_finite() && amp[i] as f64 >= gate && range[i].is_finite() && range[i] > 0.0) as usize;
    }
    let first = (5..bins).find(|&b| n[b] >= 10 && 2 * pass[b] < n[b]);
    Ok(first
        .map(|b| (b as f64 + 0.5) * BIN_M)
        .ok_or_else(|| format!("more than half of the wall passes the gate up to {} m", bins as f64 * BIN_M)))
}
