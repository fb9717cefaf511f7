//! Width of the falling stream below a slit against height (the paper's observation: with
//! air the stream contracts).

use nalgebra::Vector3;

/// The stream in one horizontal band below the slit.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StreamSlice {
    /// Depth of the band centre below the slit floor, m.
    pub depth: f64,
    /// Height of the band centre, m.
    pub z: f64,
    /// Falling IPs in the band.
    pub count: usize,
    /// Mean x of those IPs, m.
    pub x_mean: f64,
    /// Width 2 sqrt(3) std(x): the full width of a uniform strip of the same variance (n IPs
    /// at spacing s across a strip give s sqrt(n^2 - 1), the strip's n s to O(1/n^2)), m.
    pub width: f64,
    /// Range max(x) - min(x) of the IPs in the band, m.
    pub x_range: f64,
}

/// The stream's width in bands of `band` m below the slit floor at `z_floor`, counting the
/// IPs that fall (v_z < -`v_min`) within `half_width` of the slit centre `x_center`
/// horizontally (so that heaps and wall flows are left out); bands with fewer than
/// `min_count` such IPs are skipped.
#[allow(clippy::too_many_arguments)] // the geometry of the slit and the filter, all plain numbers
pub fn stream_width(
    x: &[Vector3<f64>],
    v: &[Vector3<f64>],
    z_floor: f64,
    x_center: f64,
    half_width: f64,
    band: f64,
    v_min: f64,
    min_count: usize,
) -> Vec<StreamSlice> {
    let mut bands: Vec<Vec<f64>> = Vec::new();
    for (p, u) in x.iter().zip(v) {
        let depth = z_floor - p.z;
        if depth < 0.0 || u.z >= -v_min || (p.x - x_center).abs() > half_width {
            continue;
        }
        let k = (depth / band) as usize;
        if bands.len() <= k {
            bands.resize(k + 1, Vec::new());
        }
        bands[k].push(p.x);
    }
    bands
        .iter()
        .enumerate()
        .filter(|(_, b)| b.len() >= min_count.max(1))
        .map(|(k, b)| {
            let n = b.len() as f64;
            let mean = b.iter().sum::<f64>() / n;
            let var = b.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
            let lo = b.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = b.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let depth = (k as f64 + 0.5) * band;
            StreamSlice {
                depth,
                z: z_floor - depth,
                count: b.len(),
                x_mean: mean,
                width: 2.0 * 3f64.sqrt() * var.sqrt(),
                x_range: hi - lo,
            }
        })
        .collect()
}

/// The count-weighted mean over several states (frames) of [`stream_width`] slices taken
/// with the same band: per band, width, mean x and range averaged with the IP counts as
/// weights, count summed.
pub fn mean_stream(frames: &[Vec<StreamSlice>]) -> Vec<StreamSlice> {
    let mut acc: Vec<StreamSlice> = Vec::new();
    for fr in frames {
        for sl in fr {
            let pos = acc.iter().position(|a| (a.depth - sl.depth).abs() < 1e-9);
            let n = sl.count as f64;
            match pos {
                Some(k) => {
                    let a = &mut acc[k];
                    a.width += sl.width * n;
                    a.x_mean += sl.x_mean * n;
                    a.x_range += sl.x_range * n;
                    a.count += sl.count;
                }
                None => acc.push(StreamSlice {
                    width: sl.width * n,
                    x_mean: sl.x_mean * n,
                    x_range: sl.x_range * n,
                    ..sl.clone()
                }),
            }
        }
    }
    for a in acc.iter_mut() {
        let n = a.count.max(1) as f64;
        a.width /= n;
        a.x_mean /= n;
        a.x_range /= n;
    }
    acc.sort_by(|a, b| a.depth.total_cmp(&b.depth));
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A uniform strip of IPs at spacing s across a width W = n s gives width W (the
    /// 2 sqrt(3) std of n points at spacing s is s sqrt(n^2 - 1): W to 1/(2 n^2) = 0.1 %);
    /// resting IPs and IPs above the floor are ignored.
    #[test]
    fn uniform_strip_has_its_width() {
        let s = 1e-3;
        let n = 20;
        let mut x = vec![];
        let mut v = vec![];
        for i in 0..n {
            for k in 0..5 {
                x.push(Vector3::new(
                    0.04 + (i as f64 + 0.5) * s,
                    0.0,
                    0.1 - k as f64 * s,
                ));
                v.push(Vector3::new(0.0, 0.0, -1.0));
            }
        }
        x.push(Vector3::new(0.0, 0.0, 0.05));
        v.push(Vector3::zeros());
        x.push(Vector3::new(0.05, 0.0, 0.2));
        v.push(Vector3::new(0.0, 0.0, -1.0));
        let r = stream_width(&x, &v, 0.1005, 0.05, 0.05, 0.01, 0.05, 3);
        assert_eq!(r.len(), 1);
        let w = n as f64 * s;
        assert!((r[0].width - w).abs() < 0.01 * w, "{}", r[0].width);
        assert_eq!(r[0].count, 100);
        assert!((r[0].x_mean - 0.05).abs() < 1e-12);
        // Averaging a frame with itself changes nothing but the count.
        let m = mean_stream(&[r.clone(), r.clone()]);
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].count, 200);
        assert!((m[0].width - r[0].width).abs() < 1e-15);
    }
}
