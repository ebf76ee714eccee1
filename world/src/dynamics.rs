//! The double integrator (1), x_i' = rho_i, rho_i' = u_i, integrated exactly over one step
//! with the input held constant (zero-order hold):
//!   x <- x + rho dt + u dt^2 / 2,   rho <- rho + u dt.

/// One exact zero-order-hold step of (1) for one agent (slices of length n).
pub fn zoh_step(position: &mut [f64], velocity: &mut [f64], input: &[f64], dt: f64) {
    let half_dt2 = 0.5 * dt * dt;
    for k in 0..position.len() {
        position[k] += velocity[k] * dt + input[k] * half_dt2;
        velocity[k] += input[k] * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_input_is_integrated_exactly_whatever_the_step() {
        // x(t) = x0 + v0 t + u t^2 / 2 exactly, in 1 step of 2.0 or 1000 steps of 0.002.
        for steps in [1, 1000] {
            let dt = 2.0 / steps as f64;
            let (mut x, mut v) = ([1.0, -1.0], [0.5, 0.0]);
            for _ in 0..steps {
                zoh_step(&mut x, &mut v, &[0.25, -1.0], dt);
            }
            assert!((x[0] - (1.0 + 1.0 + 0.5)).abs() < 1e-12, "{x:?}");
            assert!((x[1] - (-1.0 - 2.0)).abs() < 1e-12);
            assert!((v[0] - 1.0).abs() < 1e-12 && (v[1] + 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn zero_input_moves_at_constant_velocity() {
        let (mut x, mut v) = ([0.0], [3.0]);
        zoh_step(&mut x, &mut v, &[0.0], 0.1);
        assert!((x[0] - 0.3).abs() < 1e-15);
        assert_eq!(v, [3.0]);
    }
}
