//! Fits with the shape fixed: the grasping paper's manual mode (section
//! IV: "the user specifies the composite model feature (with fixed shape
//! parameters) and either selects a measurement with which the best-fit is
//! initiated or provides an initial guess of the position"). Only the pose
//! is fitted: a sphere's centre, a cylinder's axis line; the radius stays
//! as given. The paper notes the price: "with the fixing of the shape
//! parameters more local minima occur", and a camera that shrinks curved
//! surfaces (a 5 cm cylinder seen as 4.25 cm) pulls a fixed-radius fit's
//! centre towards the camera by the deficit.
//!
//! Each wrapper drops the radius from its model's Levenberg-Marquardt
//! parameters and keeps the rest of the model's residual and step, so the
//! free-radius and fixed-radius fits share one definition of the surface.

use super::cylinder::finish;
use super::{Cylinder, FitResult, FitSettings, LsqModel, Primitive, PrimitiveError, Sphere};
use super::{robust_fit, usable};
use glam::DVec3;

/// A sphere whose radius is not a parameter.
#[derive(Debug, Clone, Copy)]
struct SphereAtRadius(Sphere);

impl LsqModel<3> for SphereAtRadius {
    fn residual(&self, p: DVec3) -> f64 {
        self.0.residual(p)
    }

    fn residual_gradient(&self, p: DVec3) -> (f64, [f64; 3]) {
        let (r, g) = self.0.residual_gradient(p);
        (r, [g[0], g[1], g[2]])
    }

    fn step(&self, d: &[f64; 3]) -> Option<Self> {
        self.0.step(&[d[0], d[1], d[2], 0.0]).map(SphereAtRadius)
    }

    fn recentre(&self, points: &[DVec3], idx: &[usize]) -> Self {
        SphereAtRadius(self.0.recentre(points, idx))
    }

    fn diverged(&self, scale: f64) -> bool {
        // The radius is given, so only the centre can run away.
        !super::less((self.0.centre).length(), 1e3 * scale.max(1.0))
    }
}

/// A cylinder whose radius is not a parameter.
#[derive(Debug, Clone, Copy)]
struct CylinderAtRadius(Cylinder);

impl LsqModel<4> for CylinderAtRadius {
    fn residual(&self, p: DVec3) -> f64 {
        self.0.residual(p)
    }

    fn residual_gradient(&self, p: DVec3) -> (f64, [f64; 4]) {
        let (r, g) = self.0.residual_gradient(p);
        (r, [g[0], g[1], g[2], g[3]])
    }

    fn step(&self, d: &[f64; 4]) -> Option<Self> {
        self.0.step(&[d[0], d[1], d[2], d[3], 0.0]).map(CylinderAtRadius)
    }

    fn recentre(&self, points: &[DVec3], idx: &[usize]) -> Self {
        CylinderAtRadius(self.0.recentre(points, idx))
    }

    fn diverged(&self, scale: f64) -> bool {
        !super::less(self.0.point.length(), 1e3 * scale.max(1.0))
    }
}

/// Fits the centre of a sphere of `init.radius` to the finite points of
/// `points`, from `init` (segment-and-fit rounds as [`super::fit_sphere`]).
pub fn fit_sphere_fixed_radius(points: &[DVec3], init: Sphere, s: &FitSettings) -> Result<FitResult, PrimitiveError> {
    if !(init.centre.is_finite() && init.radius > 0.0 && init.radius.is_finite()) {
        return Err(PrimitiveError::InvalidInitial(format!("{init:?}")));
    }
    let (idx, needed) = usable(points, s, 3, false)?;
    let r = robust_fit(SphereAtRadius(init), points, &idx, s, needed, false)?;
    Ok(FitResult { primitive: Primitive::Sphere(r.model.0), inliers: r.inliers, rms_m: r.rms_m, iterations: r.rounds })
}

/// Fits the axis line of a cylinder of `init.radius` to the finite points
/// of `points`, from `init` (its `extent` ignored; segment-and-fit rounds
/// as [`super::fit_cylinder`]).
pub fn fit_cylinder_fixed_radius(points: &[DVec3], init: Cylinder, s: &FitSettings) -> Result<FitResult, PrimitiveError> {
    let c = Cylinder { axis: init.axis.normalize_or_zero(), ..init };
    if !(c.point.is_finite() && c.axis.length() > 0.5 && c.radius > 0.0 && c.radius.is_finite()) {
        return Err(PrimitiveError::InvalidInitial(format!("{init:?}")));
    }
    let (idx, needed) = usable(points, s, 4, false)?;
    let r = robust_fit(CylinderAtRadius(c), points, &idx, s, needed, false)?;
    let c = finish(r.model.0, points, &r.inliers);
    Ok(FitResult { primitive: Primitive::Cylinder(c), inliers: r.inliers, rms_m: r.rms_m, iterations: r.rounds })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Points on a sphere's visible cap (as a camera at the origin sees
    /// it) with Gaussian noise, and 30 % outliers in its box.
    fn sphere_points(s: Sphere, noise: f64, seed: u64) -> Vec<DVec3> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let towards = -s.centre.normalize();
        let mut pts = Vec::new();
        while pts.len() < 700 {
            let d = DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            let Some(d) = d.try_normalize() else { continue };
            if d.dot(towards) < 0.3 {
                continue;
            }
            let n: f64 = (0..12).map(|_| rng.random_range(-0.5..0.5)).sum::<f64>() * noise;
            pts.push(s.centre + d * (s.radius + n));
        }
        for _ in 0..300 {
            let o = DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)) * 2.0 * s.radius;
            pts.push(s.centre + o);
        }
        pts
    }

    #[test]
    fn a_fixed_radius_sphere_finds_its_centre_and_keeps_its_radius() {
        let truth = Sphere { centre: DVec3::new(0.05, -0.02, 0.8), radius: 0.045 };
        let pts = sphere_points(truth, 0.002, 7);
        let start = Sphere { centre: truth.centre + DVec3::new(0.015, -0.01, 0.02), radius: truth.radius };
        let f = fit_sphere_fixed_radius(&pts, start, &FitSettings { sigma_m: 0.002, ..FitSettings::default() }).unwrap();
        let Primitive::Sphere(s) = f.primitive else { panic!() };
        assert_eq!(s.radius, truth.radius);
        // 2 mm noise on ~700 cap points: the centre within 1.5 mm (the cap
        // spans about 110 degrees, so depth is the least determined).
        assert!((s.centre - truth.centre).length() < 0.0015, "{:?}", s.centre - truth.centre);
        assert!(f.inliers.len() >= 650, "{}", f.inliers.len());
    }

    #[test]
    fn a_sphere_held_at_too_large_a_radius_moves_its_centre_away() {
        // The paper's trade: a camera that shows a 4.5 cm sphere as 4 cm,
        // fitted at 4.5 cm, puts the centre farther away along the view.
        // Moving the centre by z away changes a cap point's residual by
        // z cos(phi) - deficit (phi from the view direction), so least
        // squares over a cap uniform in area out to cos(phi) = c gives
        // z = deficit mean(cos) / mean(cos^2)
        //   = deficit ((1 + c) / 2) / ((1 + c + c^2) / 3) = 1.40 x 5 mm.
        let seen = Sphere { centre: DVec3::new(0.0, 0.0, 0.8), radius: 0.040 };
        let pts = sphere_points(seen, 0.0005, 9);
        let start = Sphere { centre: seen.centre, radius: 0.045 };
        let f = fit_sphere_fixed_radius(&pts, start, &FitSettings { sigma_m: 0.002, ..FitSettings::default() }).unwrap();
        let Primitive::Sphere(s) = f.primitive else { panic!() };
        let dz = s.centre.z - seen.centre.z;
        let c: f64 = 0.3;
        let want = 0.005 * ((1.0 + c) / 2.0) / ((1.0 + c + c * c) / 3.0);
        // 0.5 mm: 700 random cap points and 0.5 mm of noise.
        assert!((dz - want).abs() < 0.0005, "moved {dz} m along the view, expected {want}");
    }

    #[test]
    fn a_fixed_radius_cylinder_finds_its_axis() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let truth =
            Cylinder { point: DVec3::new(-0.1, 0.0, 0.9), axis: DVec3::new(0.1, -1.0, 0.2).normalize(), radius: 0.05, extent: [0.0, 0.0] };
        let (u, v) = crate::primitives::basis(truth.axis);
        let mut pts = Vec::new();
        for _ in 0..800 {
            // The half facing the camera (-z side).
            let a: f64 = rng.random_range(std::f64::consts::PI * 0.6..std::f64::consts::PI * 1.4);
            let h: f64 = rng.random_range(-0.08..0.08);
            let n: f64 = (0..12).map(|_| rng.random_range(-0.5..0.5)).sum::<f64>() * 0.002;
            let dir = u * a.cos() + v * a.sin();
            let dir = if dir.z > 0.0 { -dir } else { dir };
            pts.push(truth.point + truth.axis * h + dir * (truth.radius + n));
        }
        for _ in 0..340 {
            pts.push(truth.point + DVec3::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1)));
        }
        let start = Cylinder {
            point: truth.point + DVec3::new(0.01, 0.0, -0.01),
            axis: DVec3::new(0.0, -1.0, 0.0),
            radius: 0.05,
            extent: [0.0, 0.0],
        };
        let f = fit_cylinder_fixed_radius(&pts, start, &FitSettings { sigma_m: 0.002, ..FitSettings::default() }).unwrap();
        let Primitive::Cylinder(c) = f.primitive else { panic!() };
        assert_eq!(c.radius, 0.05);
        // Within 1 degree and 2 mm (the noise over 800 points of half a
        // side), as the free fits are held to.
        assert!(c.axis.dot(truth.axis).abs() > 1f64.to_radians().cos(), "{:?}", c.axis);
        assert!(c.axis_distance(truth.point) < 0.002, "{}", c.axis_distance(truth.point));
    }

    #[test]
    fn an_invalid_start_is_refused() {
        let pts = sphere_points(Sphere { centre: DVec3::new(0.0, 0.0, 1.0), radius: 0.05 }, 0.001, 1);
        let s = FitSettings::default();
        assert!(matches!(
            fit_sphere_fixed_radius(&pts, Sphere { centre: DVec3::ZERO, radius: -1.0 }, &s),
            Err(PrimitiveError::InvalidInitial(_))
        ));
        let c = Cylinder { point: DVec3::ZERO, axis: DVec3::ZERO, radius: 0.05, extent: [0.0, 0.0] };
        assert!(matches!(fit_cylinder_fixed_radius(&pts, c, &s), Err(PrimitiveError::InvalidInitial(_))));
    }
}
