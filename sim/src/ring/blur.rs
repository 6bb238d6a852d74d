//! The optics' blur: a Gaussian point-spread function of standard
//! deviation `sigma` pixels (assumed: neither the mirror's nor the lens's
//! PSF is given by the laser-ring paper), applied as two 1-D passes (rows,
//! then columns). The kernel reaches `KERNEL_SIGMAS` sigma and is
//! normalised to sum 1; light blurred past the image border is lost.

use rayon::prelude::*;

/// Half-width of the kernel in sigma (the Gaussian beyond 3.5 sigma holds
/// 4.7e-4 of the light: assumed negligible).
pub const KERNEL_SIGMAS: f64 = 3.5;

/// The normalised 1-D kernel of `sigma` px, taps `-r..=r`.
pub fn kernel(sigma: f64) -> Vec<f64> {
    if sigma <= 0.0 {
        return vec![1.0];
    }
    let r = (KERNEL_SIGMAS * sigma).ceil() as i64;
    let k: Vec<f64> = (-r..=r).map(|i| (-0.5 * (i as f64 / sigma).powi(2)).exp()).collect();
    let s: f64 = k.iter().sum();
    k.into_iter().map(|v| v / s).collect()
}

/// Blurs the `w x h` row-major image in place.
pub fn gaussian_blur(img: &mut [f64], w: usize, h: usize, sigma: f64) {
    let k = kernel(sigma);
    if k.len() == 1 || img.len() != w * h {
        return;
    }
    let r = (k.len() / 2) as i64;
    let mut tmp = vec![0.0; w * h];
    tmp.par_chunks_mut(w).zip(img.par_chunks(w)).for_each(|(out, row)| {
        for (x, o) in out.iter_mut().enumerate() {
            let mut s = 0.0;
            for (j, kv) in k.iter().enumerate() {
                let xx = x as i64 + j as i64 - r;
                if xx >= 0 && (xx as usize) < w {
                    s += kv * row[xx as usize];
                }
            }
            *o = s;
        }
    });
    img.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        for (x, o) in out.iter_mut().enumerate() {
            let mut s = 0.0;
            for (j, kv) in k.iter().enumerate() {
                let yy = y as i64 + j as i64 - r;
                if yy >= 0 && (yy as usize) < h {
                    s += kv * tmp[yy as usize * w + x];
                }
            }
            *o = s;
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_keeps_the_light_and_spreads_a_point_by_sigma() {
        let (w, h) = (41, 41);
        let mut img = vec![0.0; w * h];
        img[20 * w + 20] = 1.0;
        gaussian_blur(&mut img, w, h, 1.5);
        let sum: f64 = img.iter().sum();
        assert!((sum - 1.0).abs() < 1e-12, "{sum}");
        // Second moment along x: sigma^2, less 0.6 % for the kernel's cut at
        // 3.5 sigma (2 * 3.5 * phi(3.5) = 0.0061); 1 % allowed.
        let var: f64 = (0..w * h).map(|i| img[i] * ((i % w) as f64 - 20.0).powi(2)).sum();
        assert!((var - 2.25).abs() < 2.25e-2, "{var}");
        let mut flat = vec![1.0; 9];
        gaussian_blur(&mut flat, 3, 3, 0.0);
        assert_eq!(flat, vec![1.0; 9]);
    }
}
