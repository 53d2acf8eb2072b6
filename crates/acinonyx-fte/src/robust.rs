//! Robust statistics of the initialisation: the median and outlier-rejecting straight-line fits.

pub(crate) fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Least-squares line y = a + b·t over the given samples; None with fewer than two distinct t.
fn line_fit(t: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let n = t.len() as f64;
    if t.len() < 2 {
        return None;
    }
    let (mt, my) = (t.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let stt: f64 = t.iter().map(|v| (v - mt) * (v - mt)).sum();
    if stt <= 0.0 {
        return None;
    }
    let sty: f64 = t.iter().zip(y).map(|(a, b)| (a - mt) * (b - my)).sum();
    let b = sty / stt;
    Some((my - b * mt, b))
}

/// Robust line fit: least squares, then again without samples beyond 3 median absolute deviations.
pub(crate) fn robust_line(t: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let (a, b) = line_fit(t, y)?;
    let mut res: Vec<f64> = t
        .iter()
        .zip(y)
        .map(|(ti, yi)| (yi - a - b * ti).abs())
        .collect();
    let mad = median(&mut res.clone())?.max(1e-9);
    res = t
        .iter()
        .zip(y)
        .map(|(ti, yi)| (yi - a - b * ti).abs())
        .collect();
    let keep: Vec<usize> = (0..t.len())
        .filter(|&i| res[i] <= 3.0 * 1.4826 * mad)
        .collect();
    let tk: Vec<f64> = keep.iter().map(|&i| t[i]).collect();
    let yk: Vec<f64> = keep.iter().map(|&i| y[i]).collect();
    line_fit(&tk, &yk).or(Some((a, b)))
}
