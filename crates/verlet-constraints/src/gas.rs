//! Balloons: closed polygons filled with an ideal gas (the pressure model of Matyka and
//! Ollila), whose pressure `P = n R T / A` follows the amount and temperature of the gas as
//! they change at run time.
//!
//! Where an area constraint ([`crate::AreaConstraints`]) holds a polygon at a target area
//! whatever it takes, a balloon's gas pushes with the pressure its amount, temperature and
//! area give, against an ambient pressure outside, and the skin holds what is left: a
//! balloon with a slack skin settles where the gas pressure equals the ambient one, at
//! `A = n R T / P_ambient`, and one with a taut skin where the skin's tension carries the
//! difference.
//!
//! In 2D a pressure is a force per metre of boundary (N/m), `n R T` an energy (N m), and
//! the gas pushes each point along the area gradient `dA/dp_i = 1/2 perp(p_{i+1} - p_{i-1})`
//! with the net pressure `p(A) = n R T / A - P_ambient`: a force, as in Matyka's model,
//! which the stage applies at the start of each substep (a position step of
//! `h^2 w_i p(A) dA/dp_i`, before the iterations) and which the skin's constraints then
//! hold. At rest the area the step is taken at is the area the substep ends at, so the
//! equilibrium is the gas law's exactly, whatever the substep. The forces sum to zero, so
//! the gas moves no centre of mass.
//!
//! A step taken at the start is explicit, and stable while `(omega h)^2 = h^2 n R T W / A^2`
//! (`W = sum w_i |dA/dp_i|^2`), the gas's stiffest mode, stays below about 4. A balloon
//! crushed small is that stiff: beyond `(omega h)^2 = 1` the step is divided by it, which
//! bounds the area one substep adds to about the area the balloon has: a balloon crushed
//! flat, whose gas's energy is unbounded, opens again to 90 % of its area in 3 frames at
//! 8 x 2 and swings past it to 1.7 times before it settles, finite throughout
//! (`a_balloon_crushed_flat_opens_again` in `tests/catalogue.rs`). A gas has no stiffness
//! to scale and no
//! constraint to project, so the set has no [`crate::Projection`]: the same step serves a
//! world of any.
//!
//! Give the balloon's stage before the stage of its skin: the skin then has the last word
//! in each iteration. A balloon with a taut skin in equilibrium is held by its skin's
//! tension (`T = P R cos(pi / n)` on a regular `n`-gon of radius `R`, Laplace's law); how
//! close the skin's solve comes to it depends on the skin's solver, as for any load it
//! carries.
//!
//! ```
//! use verlet_constraints::{Balloons, Gas};
//! use verlet_core::{Point, Points, math::vec2};
//!
//! let mut points = Points::new();
//! let square = points.add_all(&[
//!     Point::new(vec2(0.0, 0.0)), Point::new(vec2(1.0, 0.0)),
//!     Point::new(vec2(1.0, 1.0)), Point::new(vec2(0.0, 1.0)),
//! ])?;
//! let mut balloons = Balloons::new();
//! // 0.01 mol at 300 K in 1 m^2: n R T / A = 24.9 N/m.
//! let k = balloons.add(&points, square, Gas::new(0.01, 300.0))?;
//! assert!((balloons.gas_pressure(&points, k).unwrap() - 24.94).abs() < 0.01);
//! balloons.set_amount(k, 0.02)?; // pump more in
//! # Ok::<(), verlet_constraints::ConstraintError>(())
//! ```

use verlet_core::island::{Couplings, Edit, EditLog, Sleeping};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{CoreError, PointSlices, PointStorage, PointsMut, Stage, StepContext, Vec2};

use crate::distance::check_constraint;
use crate::error::ConstraintError;
use crate::group::{Groups, load_values, save_values};
use crate::pressure::shoelace;

/// The molar gas constant `R`, in J/(mol K).
pub const GAS_CONSTANT: f32 = 8.314_463;

/// Below this area (m^2) a balloon's pressure is taken at this area: a polygon crushed
/// flat still has a finite pressure to open with.
const MIN_AREA: f32 = 1e-12;

/// The gas in one balloon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gas {
    /// The amount of gas, in mol (finite, >= 0).
    pub amount: f32,
    /// Its temperature, in K (finite, > 0).
    pub temperature: f32,
    /// The pressure outside, in N/m (finite, >= 0): 0 is a vacuum.
    pub ambient: f32,
}

impl Gas {
    /// `amount` mol of gas at `temperature` K, in a vacuum.
    pub fn new(amount: f32, temperature: f32) -> Self {
        Gas {
            amount,
            temperature,
            ambient: 0.0,
        }
    }

    /// The same gas with the pressure outside at `ambient` N/m.
    pub fn with_ambient(mut self, ambient: f32) -> Self {
        self.ambient = ambient;
        self
    }

    /// `n R T`, in N m: the gas pressure times the area it fills.
    pub fn energy(&self) -> f32 {
        self.amount * GAS_CONSTANT * self.temperature
    }

    /// The amount that fills `area` m^2 at the ambient pressure, in mol: the gas of a
    /// balloon that starts at rest with a slack skin.
    pub fn amount_for(area: f32, temperature: f32, ambient: f32) -> f32 {
        ambient * area / (GAS_CONSTANT * temperature)
    }

    /// Checks every parameter: amount finite and >= 0, temperature finite and > 0,
    /// ambient pressure finite and >= 0, and `n R T` finite.
    pub fn validate(&self) -> Result<(), ConstraintError> {
        let bad = |what: &'static str, value: f32| ConstraintError::InvalidGas { what, value };
        if !(self.amount.is_finite() && self.amount >= 0.0) {
            return Err(bad("amount (mol)", self.amount));
        }
        if !(self.temperature.is_finite() && self.temperature > 0.0) {
            return Err(bad("temperature (K)", self.temperature));
        }
        if !(self.ambient.is_finite() && self.ambient >= 0.0) {
            return Err(bad("ambient pressure (N/m)", self.ambient));
        }
        if !self.energy().is_finite() {
            return Err(bad("n R T (N m)", self.energy()));
        }
        Ok(())
    }
}

/// A set of balloons, solved as one stage (see the [module docs](self)).
#[derive(Debug, Clone)]
pub struct Balloons {
    /// Every balloon's points, and the awake balloons while some points sleep.
    polygons: Groups,
    gas: Vec<Gas>,
    lambda: Vec<f32>,
    inv_dt2: f32,
    /// Scratch for one polygon's points relative to its first, and their inverse masses.
    rel: Vec<Vec2>,
    weights: Vec<f32>,
    edits: EditLog,
}

impl Default for Balloons {
    fn default() -> Self {
        Self::new()
    }
}

impl Balloons {
    /// An empty set.
    pub fn new() -> Self {
        Balloons {
            polygons: Groups::default(),
            gas: Vec::new(),
            lambda: Vec::new(),
            inv_dt2: 0.0,
            rel: Vec::new(),
            weights: Vec::new(),
            edits: EditLog::default(),
        }
    }

    /// The number of balloons.
    pub fn len(&self) -> usize {
        self.gas.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.gas.is_empty()
    }

    /// Adds a balloon over `polygon` (point indices, counter-clockwise) filled with `gas`
    /// and returns its index.
    ///
    /// Rejected: fewer than 3 points, a point named twice, an index out of range, a
    /// parameter [`Gas::validate`] refuses.
    pub fn add<S: PointStorage + ?Sized>(
        &mut self,
        points: &S,
        polygon: impl IntoIterator<Item = usize>,
        gas: Gas,
    ) -> Result<usize, ConstraintError> {
        gas.validate()?;
        self.polygons.open(polygon, points.len())?;
        self.gas.push(gas);
        self.lambda.push(0.0);
        Ok(self.polygons.close(&mut self.edits))
    }

    /// Removes every balloon from index `len` on, to undo a partly built body.
    pub fn truncate(&mut self, len: usize) {
        if len >= self.len() {
            return;
        }
        self.polygons.truncate(len, &mut self.edits);
        self.gas.truncate(len);
        self.lambda.truncate(len);
    }

    fn check(&self, k: usize) -> Result<(), ConstraintError> {
        check_constraint(k, self.len())
    }

    /// The point indices of balloon `k`, in order.
    pub fn polygon(&self, k: usize) -> Option<impl ExactSizeIterator<Item = usize> + '_> {
        self.check(k).ok()?;
        Some(self.polygons.members(k).iter().map(|&i| i as usize))
    }

    /// The gas in balloon `k`.
    pub fn gas(&self, k: usize) -> Option<Gas> {
        self.gas.get(k).copied()
    }

    /// Replaces the gas of balloon `k`. Rejected, with nothing changed: `k` out of range,
    /// a parameter [`Gas::validate`] refuses.
    pub fn set_gas(&mut self, k: usize, gas: Gas) -> Result<(), ConstraintError> {
        self.check(k)?;
        gas.validate()?;
        self.gas[k] = gas;
        self.polygons.touch(k, &mut self.edits);
        Ok(())
    }

    /// Sets the amount of gas in balloon `k` (mol): inflate or deflate it.
    pub fn set_amount(&mut self, k: usize, amount: f32) -> Result<(), ConstraintError> {
        self.check(k)?;
        self.set_gas(
            k,
            Gas {
                amount,
                ..self.gas[k]
            },
        )
    }

    /// Sets the temperature of the gas in balloon `k` (K): warm it to expand it.
    pub fn set_temperature(&mut self, k: usize, temperature: f32) -> Result<(), ConstraintError> {
        self.check(k)?;
        self.set_gas(
            k,
            Gas {
                temperature,
                ..self.gas[k]
            },
        )
    }

    /// The current signed area of balloon `k` in `points`, in m^2.
    pub fn area<S: PointStorage + ?Sized>(&self, points: &S, k: usize) -> Option<f32> {
        self.check(k).ok()?;
        let poly = self.polygons.members(k);
        let s = points.slices();
        poly.iter()
            .all(|&i| (i as usize) < s.len())
            .then(|| shoelace(poly, &s))
    }

    /// The pressure of the gas in balloon `k` at its area in `points`, `n R T / A`, in N/m.
    pub fn gas_pressure<S: PointStorage + ?Sized>(&self, points: &S, k: usize) -> Option<f32> {
        let area = self.area(points, k)?;
        Some(self.gas[k].energy() / area.abs().max(MIN_AREA))
    }

    /// The pressure balloon `k` pushed its skin outward with in the last substep, net of
    /// the ambient pressure, in N/m.
    pub fn net_pressure(&self, k: usize) -> Option<f32> {
        Some(*self.lambda.get(k)? * self.inv_dt2)
    }
}

impl Stage for Balloons {
    /// Each balloon's gas (amounts and temperatures change at run time) and the
    /// multipliers of the last substep; the polygons are checked.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        self.polygons.save_structure(out);
        let gas: Vec<f32> = self
            .gas
            .iter()
            .flat_map(|g| [g.amount, g.temperature, g.ambient])
            .collect();
        save_values(out, &gas, &self.lambda, self.inv_dt2);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, _: usize) -> Result<(), CoreError> {
        self.polygons.check_structure("balloons", input)?;
        let n = self.gas.len();
        let (gas, lambda, inv_dt2) = load_values(input, "gas", (3 * n, n), true)?;
        let gas: Vec<Gas> = gas
            .chunks_exact(3)
            .map(|g| Gas::new(g[0], g[1]).with_ambient(g[2]))
            .collect();
        if let Some(e) = gas.iter().find_map(|g| g.validate().err()) {
            return Err(CoreError::BadState {
                what: "gas".into(),
                why: e.to_string(),
            });
        }
        self.gas = gas;
        self.lambda = lambda;
        self.inv_dt2 = inv_dt2;
        Ok(())
    }

    fn name(&self) -> &str {
        "gas"
    }

    fn has_work(&self) -> bool {
        self.polygons.awake_count() > 0
    }

    fn has_velocity_work(&self) -> bool {
        false
    }

    fn validate(&self, point_count: usize) -> Result<(), CoreError> {
        self.polygons.validate("balloons", point_count)
    }

    fn take_edit(&mut self, wake: &mut dyn FnMut(usize)) -> Edit {
        self.edits.take(wake)
    }

    fn couple(&self, couplings: &mut Couplings) -> bool {
        self.polygons.couple(couplings);
        true
    }

    /// A balloon whose points sleep is skipped.
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.polygons.set_sleeping(sleeping);
    }

    /// Pushes every awake balloon's points with its gas for the substep (see the
    /// [module docs](self)).
    fn begin_substep(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        self.inv_dt2 = ctx.inv_dt2;
        let h2 = ctx.dt * ctx.dt;
        for j in 0..self.polygons.awake_count() {
            let k = self.polygons.awake(j);
            let poly = self.polygons.members(k);
            let (m, o) = (poly.len(), poly[0] as usize);
            // Scratch sized once: after the first substep these allocate nothing.
            self.rel.resize(m, Vec2::zeros());
            self.weights.resize(m, 0.0);
            for (q, &i) in poly.iter().enumerate() {
                self.rel[q] = points.offset(o, i as usize);
                self.weights[q] = points.inv_mass(i as usize);
            }
            let (rel, weights) = (&self.rel[..m], &self.weights[..m]);
            let chord = |q: usize| {
                rel[if q + 1 == m { 0 } else { q + 1 }] - rel[if q == 0 { m - 1 } else { q - 1 }]
            };
            let (mut twice, mut square) = (0.0f32, 0.0f32);
            for q in 0..m {
                let (cur, next) = (rel[q], rel[if q + 1 == m { 0 } else { q + 1 }]);
                twice += cur.x * next.y - cur.y * next.x;
                square += weights[q] * 0.25 * chord(q).norm_squared();
            }
            // The gas fills the enclosed area whatever the winding: a balloon turned
            // inside out pushes back out, mirrored.
            let area = 0.5 * twice;
            let sign = if area < 0.0 { -1.0 } else { 1.0 };
            let filled = area.abs().max(MIN_AREA);
            let gas = self.gas[k];
            let nrt = gas.energy();
            let pressure = nrt / filled - gas.ambient;
            // (omega h)^2 of the gas's stiffest mode: explicit while below 1, limited to
            // the step of that bound beyond it.
            let stiff = h2 * nrt * square / (filled * filled);
            let dl = h2 * pressure / stiff.max(1.0);
            self.lambda[k] = 0.0;
            if !(dl.is_finite() && square > 0.0) {
                continue; // every point pinned, or coincident
            }
            self.lambda[k] = dl;
            for q in 0..m {
                let g = chord(q);
                let s = weights[q] * dl * 0.5 * sign;
                points.translate(poly[q] as usize, Vec2::new(g.y * s, -g.x * s));
            }
        }
    }

    /// The gas acted at the start of the substep: nothing is left to iterate.
    fn solve(&mut self, _: &mut PointsMut<'_>, _: &StepContext) {}

    /// A balloon's gas pressure over the ambient, at its committed area: how far from
    /// slack its skin is. Only a balloon in a vacuum is never reported.
    fn strained(&self, points: &PointSlices<'_>, factor: f32, report: &mut dyn FnMut(usize, f32)) {
        for k in 0..self.len() {
            let gas = self.gas[k];
            if gas.ambient > 0.0 {
                let area = shoelace(self.polygons.members(k), points)
                    .abs()
                    .max(MIN_AREA);
                let ratio = gas.energy() / area / gas.ambient;
                if verlet_core::stage::beyond(ratio, factor) {
                    report(k, ratio);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use verlet_core::math::vec2;
    use verlet_core::{Point, Points};

    #[test]
    fn the_gas_pushes_along_the_area_gradient_with_its_net_pressure_and_no_net_force() {
        // A square of unequal masses and no skin, 0.5 m^2 short of where its gas meets the
        // ambient pressure.
        let mut points = Points::new();
        let square = points
            .add_all(&[
                Point::new(vec2(0.0, 0.0)),
                Point::new(vec2(1.0, 0.0)).with_mass(2.0),
                Point::new(vec2(1.0, 1.0)),
                Point::new(vec2(0.0, 1.0)).with_mass(0.5),
            ])
            .unwrap();
        let ambient = 100.0;
        let gas = Gas::new(Gas::amount_for(1.5, 300.0, ambient), 300.0).with_ambient(ambient);
        let mut balloons = Balloons::new();
        balloons.add(&points, square, gas).unwrap();
        let ctx = StepContext::new(0.01, 1, 1, vec2(0.0, 0.0));
        let mut view = PointsMut::from_slices(points.slices_mut());
        balloons.begin_substep(&mut view, &ctx);
        // n R T / A - P = 150 - 100 N/m.
        assert!((balloons.net_pressure(0).unwrap() - 50.0).abs() < 1e-3);
        let mut momentum = Vec2::zeros();
        for i in 0..4 {
            let moved = view.displacement(i);
            momentum += moved / view.inv_mass(i);
            // Each corner moves out along its diagonal.
            let out = view.start(i) - vec2(0.5, 0.5);
            assert!(
                verlet_core::math::cross(moved, out).abs() < 1e-7,
                "{i}: {moved:?}"
            );
            assert!(moved.dot(&out) > 0.0);
        }
        assert!(momentum.norm() < 1e-7, "{momentum:?}");
    }

    #[test]
    fn bad_gas_is_refused_and_changes_nothing() {
        let mut points = Points::new();
        let tri = points
            .add_all(&[
                Point::new(vec2(0.0, 0.0)),
                Point::new(vec2(1.0, 0.0)),
                Point::new(vec2(0.0, 1.0)),
            ])
            .unwrap();
        let mut balloons = Balloons::new();
        for gas in [
            Gas::new(-1.0, 300.0),
            Gas::new(1.0, 0.0),
            Gas::new(f32::NAN, 300.0),
            Gas::new(1.0, 300.0).with_ambient(f32::INFINITY),
            Gas::new(1e38, 1e38),
        ] {
            assert!(
                matches!(
                    balloons.add(&points, tri.clone(), gas),
                    Err(ConstraintError::InvalidGas { .. })
                ),
                "{gas:?}"
            );
        }
        assert!(balloons.add(&points, [0, 1], Gas::new(1.0, 300.0)).is_err());
        assert!(balloons.is_empty());
        let k = balloons.add(&points, tri, Gas::new(1.0, 300.0)).unwrap();
        assert!(balloons.set_temperature(k, -3.0).is_err());
        assert_eq!(balloons.gas(k), Some(Gas::new(1.0, 300.0)));
    }
}
