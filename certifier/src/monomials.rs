//! Monomial bases: the power vector phi(r, d) of eq. (10)-(11), all monomials in r
//! variables of total degree <= d, in graded order (degree, then lexicographically
//! descending exponents: 1, t0, t1, t2, t0^2, t0*t1, ...).

use formation_core::Monomial;

/// phi(r, d): every monomial of degree <= d in r variables, graded order, constant first.
pub fn power_vector(r: usize, d: u32) -> Vec<Monomial> {
    let mut out = Vec::new();
    for deg in 0..=d {
        let mut cur = vec![0u32; r];
        exponents_of_degree(r, deg, 0, &mut cur, &mut out);
    }
    out
}

fn exponents_of_degree(r: usize, left: u32, k: usize, cur: &mut Vec<u32>, out: &mut Vec<Monomial>) {
    if r == 0 {
        if left == 0 {
            out.push(Vec::new());
        }
        return;
    }
    if k == r - 1 {
        cur[k] = left;
        out.push(cur.clone());
        cur[k] = 0;
        return;
    }
    for e in (0..=left).rev() {
        cur[k] = e;
        exponents_of_degree(r, left - e, k + 1, cur, out);
    }
    cur[k] = 0;
}

/// l(r, d) = C(r + d, d), the length of phi(r, d).
pub fn power_vector_len(r: usize, d: u32) -> usize {
    // C(r + k, k) = C(r + k - 1, k - 1) (r + k) / k, exact at every step; saturating, so that
    // a huge degree is a huge number (and refused), never a wrapped one.
    let mut c: u128 = 1;
    for k in 1..=u128::from(d) {
        c = c.saturating_mul(r as u128 + k) / k;
        if c > usize::MAX as u128 {
            return usize::MAX;
        }
    }
    c as usize
}

/// Exponent-wise sum of two monomials.
pub fn mono_add(a: &[u32], b: &[u32]) -> Monomial {
    a.iter().zip(b).map(|(x, y)| x + y).collect()
}

/// `a - b` when `b` divides `a`.
pub fn mono_sub(a: &[u32], b: &[u32]) -> Option<Monomial> {
    a.iter().zip(b).map(|(x, y)| x.checked_sub(*y)).collect()
}

/// d = ceil(deg / 2), the half degree of eq. (10).
pub fn half_degree(deg: u32) -> u32 {
    deg.div_ceil(2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_vector_order_and_length() {
        let p = power_vector(2, 2);
        assert_eq!(
            p,
            vec![
                vec![0, 0],
                vec![1, 0],
                vec![0, 1],
                vec![2, 0],
                vec![1, 1],
                vec![0, 2]
            ]
        );
        for r in 0..5 {
            for d in 0..4 {
                assert_eq!(
                    power_vector(r, d).len(),
                    power_vector_len(r, d),
                    "r={r} d={d}"
                );
            }
        }
        assert_eq!(power_vector_len(3, 1), 4);
        assert_eq!(power_vector(0, 2), vec![Vec::<u32>::new()]);
    }

    #[test]
    fn monomial_arithmetic() {
        assert_eq!(mono_add(&[1, 0, 2], &[0, 1, 1]), vec![1, 1, 3]);
        assert_eq!(mono_sub(&[1, 1, 3], &[0, 1, 1]), Some(vec![1, 0, 2]));
        assert_eq!(mono_sub(&[0, 1], &[1, 0]), None);
        assert_eq!(half_degree(3), 2);
        assert_eq!(half_degree(2), 1);
        assert_eq!(half_degree(0), 0);
    }
}
