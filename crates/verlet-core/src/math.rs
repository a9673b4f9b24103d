//! The math types of verlet: nalgebra's, in f32, so parry2d's points and isometries are ours.
//!
//! Conventions: metres, kilograms, seconds; +x right, +y up; angles in radians,
//! counter-clockwise positive; a polygon wound counter-clockwise has positive area.

/// A 2D vector in metres (or metres per second, newtons, ...), `nalgebra::Vector2<f32>`.
pub type Vec2 = nalgebra::Vector2<f32>;

/// A 2D point, `nalgebra::Point2<f32>`: the point type parry2d uses.
pub type Point2 = nalgebra::Point2<f32>;

/// A rigid transform (rotation then translation), `nalgebra::Isometry2<f32>`: parry2d's.
pub type Isometry2 = nalgebra::Isometry2<f32>;

/// Shorthand for [`Vec2::new`].
#[inline]
pub fn vec2(x: f32, y: f32) -> Vec2 {
    Vec2::new(x, y)
}

/// The 2D cross product `a.x * b.y - a.y * b.x`: the sine of the angle from `a` to `b`
/// times both lengths, positive when `b` is counter-clockwise of `a`.
#[inline]
pub fn cross(a: Vec2, b: Vec2) -> f32 {
    a.x * b.y - a.y * b.x
}

/// Solves the tridiagonal system `A x = rhs` in place by the Thomas algorithm: `A` has the
/// diagonal `diag`, `upper[q] = A[q][q + 1]` and `lower[q] = A[q + 1][q]` (each at least
/// `diag.len() - 1` long). On return `rhs` holds `x` and `diag` the pivots. O(n), without
/// pivoting: for the diagonally dominant or symmetric positive definite systems of chains.
/// Returns false, `rhs` half eliminated, if a pivot is zero, subnormal or NaN.
///
/// ```
/// use verlet_core::math::solve_tridiagonal;
/// // [2 -1 0; -1 2 -1; 0 -1 2] x = [1, 0, 1]: x = [1, 1, 1].
/// let (mut diag, off, mut rhs) = ([2.0f32; 3], [-1.0f32; 2], [1.0f32, 0.0, 1.0]);
/// assert!(solve_tridiagonal(&mut diag, &off, &off, &mut rhs));
/// assert!(rhs.iter().all(|&x| (x - 1.0).abs() < 1e-6));
/// ```
pub fn solve_tridiagonal(diag: &mut [f32], lower: &[f32], upper: &[f32], rhs: &mut [f32]) -> bool {
    let n = diag.len();
    let rhs = &mut rhs[..n];
    for q in 0..n {
        if q > 0 {
            let factor = lower[q - 1] / diag[q - 1];
            diag[q] -= factor * upper[q - 1];
            rhs[q] -= factor * rhs[q - 1];
        }
        if diag[q].is_nan() || diag[q].abs() <= f32::MIN_POSITIVE {
            return false;
        }
    }
    for q in (0..n).rev() {
        let mut x = rhs[q];
        if q + 1 < n {
            x -= upper[q] * rhs[q + 1];
        }
        rhs[q] = x / diag[q];
    }
    true
}

/// `v` turned a quarter turn counter-clockwise: `(-v.y, v.x)`.
#[inline]
pub fn perp(v: Vec2) -> Vec2 {
    Vec2::new(-v.y, v.x)
}

/// The signed angle in radians that turns `from` onto `to`, in (-pi, pi], positive
/// counter-clockwise: `atan2(cross, dot)`. Zero when either vector is zero.
#[inline]
pub fn signed_angle(from: Vec2, to: Vec2) -> f32 {
    cross(from, to).atan2(from.dot(&to))
}

/// `v` rotated counter-clockwise by the angle whose cosine and sine are given.
#[inline]
pub fn rotate(v: Vec2, cos: f32, sin: f32) -> Vec2 {
    Vec2::new(cos * v.x - sin * v.y, sin * v.x + cos * v.y)
}

/// `v / |v|`, or `None` when `|v|` is zero, subnormal or not finite.
#[inline]
pub fn try_normalize(v: Vec2) -> Option<Vec2> {
    let len = v.norm();
    (len.is_finite() && len > f32::MIN_POSITIVE).then(|| v / len)
}

/// Whether both components are finite.
#[inline]
pub fn is_finite(v: Vec2) -> bool {
    v.x.is_finite() && v.y.is_finite()
}

/// `a` and `b`, each sorted by `key`, merged into `out` (cleared first) in order of `key`
/// in one pass; where an entry of each has the same key, `a`'s comes first. How the stages
/// fold a short sorted run into a longer one without sorting the whole again.
///
/// ```
/// let mut out = Vec::new();
/// verlet_core::math::merge_by_key(&[(1, 'a'), (3, 'a')], &[(1, 'b'), (2, 'b')], |p| p.0, &mut out);
/// assert_eq!(out, [(1, 'a'), (1, 'b'), (2, 'b'), (3, 'a')]);
/// ```
pub fn merge_by_key<T: Copy, K: PartialOrd>(
    a: &[T],
    b: &[T],
    key: impl Fn(&T) -> K,
    out: &mut Vec<T>,
) {
    out.clear();
    out.reserve(a.len() + b.len());
    let (mut x, mut y) = (0, 0);
    while x < a.len() && y < b.len() {
        if key(&b[y]) < key(&a[x]) {
            out.push(b[y]);
            y += 1;
        } else {
            out.push(a[x]);
            x += 1;
        }
    }
    out.extend_from_slice(&a[x..]);
    out.extend_from_slice(&b[y..]);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_angle_is_counter_clockwise_positive() {
        let q = signed_angle(vec2(1.0, 0.0), vec2(0.0, 2.0));
        assert!((q - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert!(
            (signed_angle(vec2(0.0, 1.0), vec2(1.0, 0.0)) + std::f32::consts::FRAC_PI_2).abs()
                < 1e-6
        );
        assert_eq!(signed_angle(Vec2::zeros(), vec2(1.0, 0.0)), 0.0);
        assert_eq!(signed_angle(Vec2::zeros(), Vec2::zeros()), 0.0);
    }

    #[test]
    fn rotate_matches_signed_angle() {
        let a = vec2(0.3, -1.2);
        let b = vec2(-2.0, 0.5);
        let q = signed_angle(a, b);
        let r = rotate(a, q.cos(), q.sin());
        assert!(cross(r, b).abs() < 1e-5 && r.dot(&b) > 0.0);
    }

    #[test]
    fn try_normalize_rejects_degenerate_vectors() {
        assert!(try_normalize(Vec2::zeros()).is_none());
        assert!(try_normalize(vec2(f32::NAN, 0.0)).is_none());
        assert!(try_normalize(vec2(1e-39, 0.0)).is_none());
        assert_eq!(try_normalize(vec2(0.0, -3.0)), Some(vec2(0.0, -1.0)));
    }
}
