//! The numbers the report reads off DEM runs, apart from the drawing: the measurement spheres'
//! shear loops, the loop's end stiffening, and line fits of trends (peak against pressure).

use crate::rundata::{Run, Table};

/// One measurement sphere's shear loop: its number q (1-based) and the points
/// (gamma_xz in %, tau_xz in kPa).
pub type ShearLoop = (usize, Vec<(f64, f64)>);

/// Shear stress-strain loops of the first `most` measurement spheres of measure.csv, with the
/// engineering shear strain gamma_xz = 2 integral d_xz dt integrated by the trapezoidal rule
/// over the sample times.
pub fn shear_loops(m: &Table, most: usize) -> Result<Vec<ShearLoop>, String> {
    let (ts, sph, sxz, dxz) = (
        m.col("t_s")?,
        m.col("sphere")?,
        m.col("sxz_pa")?,
        m.col("dxz_1_s")?,
    );
    let spheres = sph.iter().fold(0.0f64, |a, b| a.max(*b)) as usize;
    let mut loops = Vec::new();
    for q in 1..=spheres.min(most) {
        let idx: Vec<usize> = (0..ts.len()).filter(|&i| sph[i] as usize == q).collect();
        let mut gamma = 0.0;
        let mut pts = Vec::with_capacity(idx.len());
        for w in 0..idx.len() {
            if w > 0 {
                let (a, b) = (idx[w - 1], idx[w]);
                gamma += (dxz[a] + dxz[b]) * (ts[b] - ts[a]); // 2 x integral of d_xz
            }
            pts.push((gamma * 100.0, sxz[idx[w]] / 1e3));
        }
        loops.push((q, pts));
    }
    Ok(loops)
}

/// Mean force near the stroke end (u > 0.9 u0) over the mean force mid-stroke (0.3 u0 < u <
/// 0.6 u0), on the loading branch of the last cycle (> 1: the loop stiffens towards the end).
pub fn end_stiffening(r: &Run) -> Result<f64, String> {
    let (u, f, v) = (
        r.trace.col("u_mm")?,
        r.trace.col("force_kn")?,
        r.trace.col("v_m_s")?,
    );
    let cyc = r.cycle_of_samples()?;
    let last = *cyc.last().unwrap_or(&0);
    let u0 = r.summary.u0_mm;
    let (mut mid, mut end) = (Vec::new(), Vec::new());
    for i in 0..u.len() {
        if cyc[i] != last || v[i] <= 0.0 {
            continue;
        }
        let x = u[i] / u0;
        if x > 0.9 {
            end.push(f[i]);
        } else if (0.3..0.6).contains(&x) {
            mid.push(f[i]);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    Ok(mean(&end) / mean(&mid))
}

/// Where the first outward stroke (u from 0 to u0, until the velocity first turns) puts its
/// force: the largest force on it (kN), the displacement at which it is reached (mm), the
/// largest force within the first 40 mm of travel over the stroke's largest (None when the
/// stroke is shorter than 40 mm), and the force at the stroke end over the largest.
///
/// Why: the published amplitude effect (reference section 4, F(60 mm) / F(40 mm) = 2.0 at
/// 1 MPa) needs the force to keep growing past 40 mm. Strokes of 40 and 60 mm travel the same
/// first 40 mm, and the force of dry sand does not depend on the speed, so a 60 mm stroke's
/// peak over its peak within 40 mm is the cycle-1 amplitude ratio the sample can give.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstStroke {
    pub peak_kn: f64,
    pub u_at_peak_mm: f64,
    pub within_40_over_peak: Option<f64>,
    pub end_over_peak: f64,
}

/// The first stroke of samples (u mm, v m/s, F kN): from the first sample to the last one
/// before v turns negative. None when the trace holds no outward motion with a positive
/// force, or a value that is not finite.
pub fn first_stroke(u: &[f64], v: &[f64], f: &[f64]) -> Option<FirstStroke> {
    let n = u.len().min(v.len()).min(f.len());
    let end = (0..n).find(|&i| v[i] < 0.0).unwrap_or(n);
    if end == 0 || !u[..end].iter().chain(&f[..end]).all(|x| x.is_finite()) {
        return None;
    }
    let k = (0..end).max_by(|&a, &b| f[a].total_cmp(&f[b]))?;
    let (peak, last) = (f[k], end - 1);
    if peak <= 0.0 || u[last] <= 0.0 {
        return None;
    }
    let within_40 = (u[last] >= 40.0).then(|| {
        (0..end)
            .filter(|&i| u[i] <= 40.0)
            .map(|i| f[i])
            .fold(f64::NEG_INFINITY, f64::max)
            / peak
    });
    Some(FirstStroke {
        peak_kn: peak,
        u_at_peak_mm: u[k],
        within_40_over_peak: within_40,
        end_over_peak: f[last] / peak,
    })
}

/// How many different x the points have (a line needs three to say anything).
pub fn distinct_x(pts: &[(f64, f64)]) -> usize {
    let mut x: Vec<f64> = pts.iter().map(|p| p.0).collect();
    x.sort_by(f64::total_cmp);
    x.dedup();
    x.len()
}

/// Least-squares line y = a + b x and its R^2.
pub fn line_fit(pts: &[(f64, f64)]) -> (f64, f64, f64) {
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    let b = sxy / sxx;
    (my - b * mx, b, sxy * sxy / (sxx * syy))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stroke that peaks at 15 mm and softens to half by its end (u = 60 sin wt, F = F(u)
    /// piecewise linear): the peak, its place and the force at the end come back, the peak
    /// within 40 mm is the peak itself; one that hardens to its end (F = u) gives 40/60 there.
    /// A trace that starts inward has no first stroke, one of 30 mm no 40 mm figure.
    #[test]
    fn first_stroke_finds_an_early_peak_and_the_softening_after_it() {
        let n = 4000;
        let w = |i: usize| std::f64::consts::PI * i as f64 / n as f64; // half a cycle
        let u: Vec<f64> = (0..=n).map(|i| 60.0 * w(i).sin()).collect();
        let v: Vec<f64> = (0..=n).map(|i| w(i).cos()).collect();
        let force = |x: f64| {
            if x <= 15.0 {
                100.0 * x / 15.0
            } else {
                100.0 - 50.0 * (x - 15.0) / 45.0
            }
        };
        let f: Vec<f64> = u.iter().map(|&x| force(x)).collect();
        let s = first_stroke(&u, &v, &f).unwrap();
        assert!((s.peak_kn - 100.0).abs() < 0.5, "{s:?}");
        assert!((s.u_at_peak_mm - 15.0).abs() < 0.5, "{s:?}");
        assert_eq!(s.within_40_over_peak, Some(1.0));
        assert!((s.end_over_peak - 0.5).abs() < 0.01, "{s:?}");
        let s = first_stroke(&u, &v, &u).unwrap();
        let within = s.within_40_over_peak.unwrap();
        assert!(
            (within - 40.0 / 60.0).abs() < 1e-3 && s.end_over_peak == 1.0,
            "{s:?}"
        );
        let inward: Vec<f64> = v.iter().map(|x| -x.abs() - 1.0).collect();
        assert!(first_stroke(&u, &inward, &f).is_none());
        let short: Vec<f64> = u.iter().map(|x| x * 0.5).collect();
        let s = first_stroke(&short, &v, &f).unwrap();
        assert!(s.within_40_over_peak.is_none(), "{s:?}");
    }

    /// Points on y = 2 + 3x give the line back with R^2 = 1; a zig-zag about y = x/2 gives the
    /// textbook least-squares slope and R^2 (x = 0..3, y = 0, 1, 0, 2: b = 0.5, a = 0,
    /// R^2 = Sxy^2 / (Sxx Syy) = 2.5^2 / (5 x 2.75)).
    #[test]
    fn line_fit_recovers_lines_and_their_r2() {
        let pts: Vec<(f64, f64)> = (0..5).map(|k| (k as f64, 2.0 + 3.0 * k as f64)).collect();
        let (a, b, r2) = line_fit(&pts);
        assert!((a - 2.0).abs() < 1e-12 && (b - 3.0).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12);
        let (a, b, r2) = line_fit(&[(0.0, 0.0), (1.0, 1.0), (2.0, 0.0), (3.0, 2.0)]);
        assert!(a.abs() < 1e-12 && (b - 0.5).abs() < 1e-12, "{a} {b}");
        assert!((r2 - 6.25 / 13.75).abs() < 1e-12, "{r2}");
        assert_eq!(distinct_x(&[(1.0, 0.0), (1.0, 2.0), (3.0, 0.0)]), 2);
    }
}
