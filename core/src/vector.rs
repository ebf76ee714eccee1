//! Small vector helpers on slices (positions, offsets in R^n).

/// a - b, componentwise.
pub fn sub(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

/// The Euclidean norm |a|.
pub fn norm(a: &[f64]) -> f64 {
    a.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// |a - b| without allocating; the same value as `norm(&sub(a, b))`.
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Every pair (i, j, |p_i - p_j|) with i < j and |p_i - p_j| < `radius`, sorted by (i, j).
///
/// A sweep along the coordinate of widest spread: points sorted by it, each compared only
/// with the points less than `radius` ahead on it, so the work is O(N log N) plus the pairs
/// that are close on that coordinate (all pairs only when every point sits in one slab of
/// width `radius`). Coordinates must be finite.
pub fn close_pairs(points: &[&[f64]], radius: f64) -> Vec<(usize, usize, f64)> {
    let Some(dim) = points.first().map(|p| p.len()) else {
        return Vec::new();
    };
    let spread = |c: usize| {
        let (lo, hi) = points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[c]), hi.max(p[c]))
            });
        hi - lo
    };
    let axis = (0..dim)
        .max_by(|&a, &b| spread(a).total_cmp(&spread(b)))
        .unwrap_or(0);
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| points[a][axis].total_cmp(&points[b][axis]));
    let mut pairs = Vec::new();
    for (k, &i) in order.iter().enumerate() {
        for &j in &order[k + 1..] {
            // Rounding is monotone and radius exact: a gap <= radius is never computed above it.
            if points[j][axis] - points[i][axis] > radius {
                break;
            }
            let d = distance(points[i], points[j]);
            if d < radius {
                pairs.push((i.min(j), i.max(j), d));
            }
        }
    }
    pairs.sort_by_key(|&(i, j, _)| (i, j));
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sweep finds exactly the pairs that comparing all pairs finds.
    #[test]
    fn close_pairs_equal_the_all_pairs_answer() {
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for dim in [1, 2, 3] {
            let points: Vec<Vec<f64>> = (0..300)
                .map(|_| (0..dim).map(|_| 40.0 * next()).collect())
                .collect();
            let refs: Vec<&[f64]> = points.iter().map(|p| p.as_slice()).collect();
            let mut all = Vec::new();
            for i in 0..refs.len() {
                for j in i + 1..refs.len() {
                    let d = norm(&sub(refs[i], refs[j]));
                    if d < 4.0 {
                        all.push((i, j, d));
                    }
                }
            }
            assert!(!all.is_empty());
            assert_eq!(close_pairs(&refs, 4.0), all, "dimension {dim}");
        }
        assert!(close_pairs(&[], 1.0).is_empty());
        let far: [&[f64]; 2] = [&[1e308], &[-1e308]];
        assert!(close_pairs(&far, 1.0).is_empty());
    }
}
