//! Multipath against an independent computation.
//!
//! `straight.toml` is a closed cylinder (radius 0.2 m, end wall at 3 m) with
//! the camera on its axis at the open entrance. A finite cylinder is convex,
//! so every two points of its inner surface see each other: the one-bounce
//! light is a plain double integral over the wall and the end cap, computed
//! here by the midpoint rule, with nothing from the simulator but the camera
//! rays. By symmetry it depends only on a pixel's angle from the axis.

mod common;
use common::*;
use std::f64::consts::{PI, TAU};
use tofpipe_core::frame::channels as ch;

const R: f64 = 0.2;
const L: f64 = 3.0;
const RHO: f64 = 0.5;
const F: f64 = 20e6;
const C0: f64 = 299_792_458.0;

/// Range error (m) of one bounce at a pixel whose ray makes angle `alpha`
/// with the axis.
fn quadrature_error(alpha: f64) -> f64 {
    let k = TAU * F / C0;
    let d = [alpha.sin(), 0.0, alpha.cos()];
    let t_wall = R / d[0].max(1e-300);
    let (t1, n1) = if t_wall * d[2] < L { (t_wall, [-1.0, 0.0, 0.0]) } else { (L / d[2], [0.0, 0.0, -1.0]) };
    let x1 = [d[0] * t1, 0.0, d[2] * t1];
    let cos_direct = -(n1[0] * d[0] + n1[2] * d[2]);
    let a_direct = RHO * cos_direct / (t1 * t1);
    let (mut re, mut im) = (0.0, 0.0);
    let mut add = |x2: [f64; 3], n2: [f64; 3], da: f64| {
        let v = [x2[0] - x1[0], x2[1] - x1[1], x2[2] - x1[2]];
        let s2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        if s2 < 1e-14 {
            return;
        }
        let s = s2.sqrt();
        let cos1 = (n1[0] * v[0] + n1[1] * v[1] + n1[2] * v[2]) / s;
        let cos2 = -(n2[0] * v[0] + n2[1] * v[1] + n2[2] * v[2]) / s;
        let r2 = (x2[0] * x2[0] + x2[1] * x2[1] + x2[2] * x2[2]).sqrt();
        let cos_e = -(n2[0] * x2[0] + n2[1] * x2[1] + n2[2] * x2[2]) / r2;
        if cos1 <= 0.0 || cos2 <= 0.0 || cos_e <= 0.0 {
            return;
        }
        let a = RHO * RHO * cos_e / (r2 * r2) * cos1 * cos2 / (PI * s2) * da;
        let phi = k * (t1 + s + r2);
        re += a * phi.cos();
        im -= a * phi.sin();
    };
    // Wall: psi x z midpoint grid; finer in z near x1 where the integrand
    // has its kink.
    let (npsi, nz) = (720, 3000);
    let (dpsi, dz) = (TAU / npsi as f64, L / nz as f64);
    for i in 0..npsi {
        let psi = (i as f64 + 0.5) * dpsi;
        let (sp, cp) = psi.sin_cos();
        for j in 0..nz {
            let z = (j as f64 + 0.5) * dz;
            add([R * cp, R * sp, z], [-cp, -sp, 0.0], R * dpsi * dz);
        }
    }
    // End cap: rho x psi midpoint grid.
    let nr = 200;
    let dr = R / nr as f64;
    for i in 0..nr {
        let rr = (i as f64 + 0.5) * dr;
        for j in 0..npsi {
            let psi = (j as f64 + 0.5) * dpsi;
            add([rr * psi.cos(), rr * psi.sin(), L], [0.0, 0.0, -1.0], rr * dr * dpsi);
        }
    }
    let phi_d = k * 2.0 * t1;
    let (tre, tim) = (a_direct * phi_d.cos() + re, -a_direct * phi_d.sin() + im);
    let phase = (-tim).atan2(tre).rem_euclid(TAU);
    C0 * phase / (2.0 * TAU * F) - t1
}

#[test]
fn one_bounce_in_straight_pipe_matches_numerical_integral_ring_by_ring() {
    let mut r = renderer("straight", "ideal", &[]);
    r.multipath = Some((1, 256));
    let f = r.render(0, 11).unwrap().frame;
    let (range, direct) = (f.channel(ch::RANGE).unwrap(), f.channel(ch::GT_RANGE_DIRECT).unwrap());
    let cam = &r.camera;
    // Rings of pixels by angle from the axis, 1 degree wide, the end cap's
    // pixels (angle below atan(0.2 / 3) = 3.81 deg) apart from the wall's.
    let width = 1f64.to_radians();
    let edge = (R / L).atan();
    let nrings = 24;
    let mut sum = vec![[0.0; 2]; nrings];
    let mut cnt = vec![[0usize; 2]; nrings];
    // Within each ring, pixels are grouped by 0.25 degree and the quadrature
    // is evaluated at each group's mean angle: the error is not linear in
    // the angle near the cap's edge, so one ring-mean angle would not do.
    let sub = 4;
    let mut groups = vec![[vec![(0.0f64, 0usize); sub], vec![(0.0f64, 0usize); sub]]; nrings];
    for row in 0..cam.height {
        for col in 0..cam.width {
            let d = cam.pixel_ray(col, row);
            let alpha = d.z.acos();
            let ring = (alpha / width) as usize;
            let wall = usize::from(alpha > edge);
            if ring < nrings {
                let i = row * cam.width + col;
                sum[ring][wall] += (range[i] - direct[i]) as f64;
                cnt[ring][wall] += 1;
                let g = ((alpha / width - ring as f64) * sub as f64) as usize;
                let e = &mut groups[ring][wall][g.min(sub - 1)];
                e.0 += alpha;
                e.1 += 1;
            }
        }
    }
    let mut worst: f64 = 0.0;
    let mut compared = 0;
    for k in 0..nrings {
        for part in 0..2 {
            // Rings that reach within 0.5 deg of the cap edge are left out:
            // there the error changes by more than 20 mm per degree (the
            // corner), faster than 0.25 degree groups resolve.
            let (lo, hi) = (k as f64 * width, (k + 1) as f64 * width);
            let near_edge = lo < edge + 0.5f64.to_radians() && hi > edge - 0.5f64.to_radians();
            if cnt[k][part] < 40 || near_edge {
                continue;
            }
            let mc = sum[k][part] / cnt[k][part] as f64;
            let q = groups[k][part].iter().filter(|g| g.1 > 0).map(|g| quadrature_error(g.0 / g.1 as f64) * g.1 as f64).sum::<f64>()
                / cnt[k][part] as f64;
            let alpha = groups[k][part].iter().map(|g| g.0).sum::<f64>() / cnt[k][part] as f64;
            eprintln!(
                "ring {k} {}: alpha {:.2} deg, {} px: MC {:.2} mm, quadrature {:.2} mm",
                ["cap", "wall"][part],
                alpha.to_degrees(),
                cnt[k][part],
                mc * 1e3,
                q * 1e3
            );
            // 1 mm: the bound. At 256 spp (BSDF and emitter sampling
            // under MIS) ring averages of the Monte Carlo estimate scatter by
            // ~0.1 mm; the quadrature grids are good to ~0.05 mm.
            assert!((mc - q).abs() < 1e-3, "ring {k} {part}: {mc} vs {q}");
            assert!(q > 1e-3, "multipath lengthens the range: {q}");
            worst = worst.max((mc - q).abs());
            compared += 1;
        }
    }
    assert!(compared >= 18, "{compared} rings");
    eprintln!("worst ring difference {:.3} mm", worst * 1e3);
}

#[test]
fn a_single_flat_wall_shows_no_multipath() {
    // A huge pipe closed by a wall 1 m ahead, its walls out of view: the
    // wall is the only thing lit, and a plane cannot light itself.
    let text = "format = \"tofpipe-scene\"\nversion = 1\n[[nodes]]\nid = \"a\"\nposition = [0.0, 0.0, 0.0]\n[[nodes]]\nid = \"b\"\nposition = [1.0, 0.0, 0.0]\nend = \"closed\"\n[[pipes]]\nid = \"p\"\nfrom = \"a\"\nto = \"b\"\ndiameter_m = 400.0\n[trajectory]\nroute = [\"a\", \"b\"]\nend_m = 0.0\n";
    let mut r = renderer_from_text(text, "ideal");
    r.multipath = Some((2, 16));
    let f = r.render(0, 1).unwrap().frame;
    let (range, direct) = (f.channel(ch::RANGE).unwrap(), f.channel(ch::GT_RANGE_DIRECT).unwrap());
    let worst = range.iter().zip(direct).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    // The cylinder wall 200 m off does get light and sends some back; at
    // 1/d^2 it is ~1e-9 of the direct light: far under 0.1 mm.
    assert!(worst < 1e-5, "worst {worst}");
}
