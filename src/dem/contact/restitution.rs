//! From a requested coefficient of restitution to the damping coefficient β of the
//! Hertz–Mindlin damper F_d = −2 √(5/6) β √(S_n m*) v_n.
//!
//! The commercial-code mapping β = ln e / √(ln² e + π²) comes from a linear spring. For a
//! Hertzian spring with this δ^¼-scaled damper the restitution does not depend on the impact
//! speed, and when the normal force is left free to turn tensile at the end of the contact the
//! mapping returns exactly the requested e (checked by [`restitution_of`] and the tests). When
//! the force is clamped at zero the same β gives a larger e (0.31 → 0.40); [`beta_for`] then
//! solves for the β that honours e, unless the commercial mapping is asked for explicitly.

/// β = ln e / √(ln² e + π²) (negative for e < 1, zero for e = 1).
pub fn commercial_beta(restitution: f64) -> f64 {
    let l = restitution.ln();
    l / (l * l + std::f64::consts::PI.powi(2)).sqrt()
}

/// Restitution of a head-on Hertzian impact with damping coefficient `beta`, from the
/// dimensionless equation x'' = −x^{3/2} − √5 |β| x^{1/4} x' (x: overlap, unit impact speed),
/// integrated with classical Runge–Kutta. With `clamp_tensile` the total force is never
/// allowed below zero.
pub fn restitution_of(beta: f64, clamp_tensile: bool) -> f64 {
    let c = 5f64.sqrt() * beta.abs();
    let accel = |x: f64, v: f64| -> f64 {
        if x <= 0.0 {
            return 0.0;
        }
        let f = -x * x.sqrt() - c * x.sqrt().sqrt() * v;
        if clamp_tensile && f > 0.0 {
            0.0
        } else {
            f
        }
    };
    // The undamped contact lasts ≈ 3.2 dimensionless time units; 4000 steps resolve it well.
    let h = 8e-4;
    let (mut x, mut v) = (0.0f64, 1.0f64);
    for _ in 0..200_000 {
        let (k1x, k1v) = (v, accel(x, v));
        let (k2x, k2v) = (
            v + 0.5 * h * k1v,
            accel(x + 0.5 * h * k1x, v + 0.5 * h * k1v),
        );
        let (k3x, k3v) = (
            v + 0.5 * h * k2v,
            accel(x + 0.5 * h * k2x, v + 0.5 * h * k2v),
        );
        let (k4x, k4v) = (v + h * k3v, accel(x + h * k3x, v + h * k3v));
        let xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        let vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if xn <= 0.0 {
            // Interpolate the crossing of x = 0 for the exit speed.
            let s = x / (x - xn);
            return -(v + s * (vn - v));
        }
        x = xn;
        v = vn;
    }
    0.0
}

/// Damping coefficient β for a requested restitution. With a free normal force the
/// commercial mapping is exact. With a clamped force, `honour` solves e(β) = e by bisection;
/// otherwise the commercial β is returned (and the contact restitutes more than asked).
pub fn beta_for(restitution: f64, clamp_tensile: bool, honour: bool) -> f64 {
    let beta = commercial_beta(restitution);
    if !clamp_tensile || !honour || restitution >= 1.0 {
        return beta;
    }
    // e(β) decreases monotonically with |β|; with the clamp even e → 0.05 needs |β| < 4.
    let (mut lo, mut hi) = (0.0f64, 4.0f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if restitution_of(-mid, true) > restitution {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    -0.5 * (lo + hi)
}
