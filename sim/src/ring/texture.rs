//! The texture image's light: the robot's own lamp at the viewpoint
//! (assumed: the laser-ring paper shows texture panoramas, Fig. 5a, but not
//! how they are lit), an isotropic point source of radiant intensity `I`.
//! A Lambertian point at distance `d` from the viewpoint with albedo `a`,
//! seen along the unit ray `r` with unit normal `n`, receives `E = I cos(i)
//! / d^2` (`cos(i) = |r . n|`) and sends back `L = a E / pi`. The lamp sits
//! at the viewpoint, so every point the camera sees is lit: no shadow ray.

/// Radiance (W m^-2 sr^-1) of a point at distance `d` (m) with
/// `cos_i = |ray . normal|` and albedo `albedo` under a lamp of
/// `intensity_w_per_sr`.
pub fn lamp_radiance(intensity_w_per_sr: f64, d: f64, cos_i: f64, albedo: f64) -> f64 {
    if d <= 0.0 {
        return 0.0;
    }
    albedo * intensity_w_per_sr * cos_i.clamp(0.0, 1.0) / (d * d) / std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_square_and_cosine() {
        let l = lamp_radiance(0.5, 0.2, 1.0, 0.5);
        assert!((l - 0.5 * 0.5 / 0.04 / std::f64::consts::PI).abs() < 1e-12);
        assert!((lamp_radiance(0.5, 0.4, 1.0, 0.5) - l / 4.0).abs() < 1e-12);
        assert!((lamp_radiance(0.5, 0.2, 0.5, 0.5) - l / 2.0).abs() < 1e-12);
        assert_eq!(lamp_radiance(0.5, 0.0, 1.0, 0.5), 0.0);
    }
}
