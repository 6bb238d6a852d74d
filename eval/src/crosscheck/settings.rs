//! The bounce settings compared, the sub-pixel grid, and how each
//! setting's samples split into passes.

/// Sub-pixel grid (n x n) over which both renderers integrate the multipath
/// phasors: tofpipe with `sensor.subpixel.n = n`, Mitsuba's direct phasor
/// with a stratified n x n sampler without jitter (the same points).
pub const SUBPIXEL_N: u32 = 4;
/// Largest number of samples per pixel in one Mitsuba render call.
pub const MAX_PASS_SPP: u32 = 512;

/// One bounce setting: tofpipe's indirect bounces and Mitsuba's max_depth.
#[derive(Debug, Clone)]
pub struct Setting {
    pub key: String,
    pub tof_bounces: u32,
    pub mi_max_depth: i32,
    /// Part of the must-show checks (unlimited bounces are only reported).
    pub checked: bool,
}

/// The bounce settings: 1 and 2 indirect bounces (checked), with
/// `like_for_like` the same `tof_unlimited` bounces on both sides
/// (reported), and tofpipe's `tof_unlimited` bounces against Mitsuba's
/// unlimited depth (reported).
pub fn settings(tof_unlimited: u32, like_for_like: bool) -> Vec<Setting> {
    let mut v = vec![
        Setting { key: "bounces_1".into(), tof_bounces: 1, mi_max_depth: 3, checked: true },
        Setting { key: "bounces_2".into(), tof_bounces: 2, mi_max_depth: 4, checked: true },
    ];
    if like_for_like {
        v.push(Setting {
            key: format!("bounces_{tof_unlimited}"),
            tof_bounces: tof_unlimited,
            mi_max_depth: tof_unlimited as i32 + 2,
            checked: false,
        });
    }
    v.push(Setting { key: "unlimited".into(), tof_bounces: tof_unlimited, mi_max_depth: -1, checked: false });
    v
}

/// Passes: at least 4 (for the noise and the jackknife), 8 from 128
/// samples on (the jackknife's standard error then has 7 degrees of
/// freedom), each at most MAX_PASS_SPP and a multiple of the sub-pixel
/// grid.
pub fn passes_for(spp: u32) -> (u32, u32) {
    let n2 = SUBPIXEL_N * SUBPIXEL_N;
    let passes = spp.div_ceil(MAX_PASS_SPP).max((spp / n2).clamp(4, 8));
    let per = spp.div_ceil(passes).div_ceil(n2).max(1) * n2;
    (passes, per)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_split_into_subpixel_multiples() {
        assert_eq!(passes_for(16), (4, 16));
        assert_eq!(passes_for(64), (4, 16));
        assert_eq!(passes_for(128), (8, 16));
        assert_eq!(passes_for(2048), (8, 256));
        assert_eq!(passes_for(4096), (8, 512));
        assert_eq!(passes_for(16384), (32, 512));
    }
}
