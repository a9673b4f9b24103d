//! Point masses stored as structure of arrays, the trait that hands their slices out, and
//! the two views a solver stage works through.
//!
//! # The state of a point
//!
//! A point is a position `x` (m), a velocity `v` (m/s), an inverse mass `w` (1/kg, 0 for a
//! pinned point), a radius (m) and the force accumulated for the next step (N). Each
//! quantity is one contiguous `f32` slice per component (`x`, `y`, `vx`, `vy`, ...), so a
//! loop over points streams through memory and vectorises.
//!
//! # Position plus displacement, not position and previous position
//!
//! Position Verlet is usually written `x' = 2x - x_prev + a h^2`, with the velocity implicit
//! in `x - x_prev`. Far from the origin that difference is taken between two large, rounded
//! numbers: at 1 km an `f32` position is rounded to 61 micrometres, so every rounding turns
//! into a velocity error of 61 um / h, and the scene heats up. verlet stores the same state
//! in the *summed form* (Hairer, Lubich, Wanner, *Geometric Numerical Integration*, on
//! round-off): the displacement `d = x' - x` is kept on its own and every correction a
//! solver makes is added to `d`, a small and precisely representable number. The large
//! position is touched once per substep, when `x += d` commits the substep. The arithmetic
//! is the same Verlet scheme; only where the rounding falls has changed.
//!
//! The commit itself rounds: at 1 km, `x + d` lands on the 61 um grid. That rounding is
//! not lost either. The commit is an exact two-sum, `x + d = x' + r`, and the residual `r`
//! (a few tens of micrometres at most) is kept per point and handed back to the next
//! substep inside its displacement. Relative positions the solvers see are then exact to
//! `f32` precision of the *displacements*, whatever the size of the coordinates, and a rope
//! 1 km from the origin swings like the same rope at the origin.
//!
//! During a substep a solver stage therefore sees, per point, the *start* of the substep
//! (`x` at the previous commit, which is also where SHAKE evaluates its gradients) and the
//! *displacement* since then (the commit residual included). The current position is `start + displacement`; the vector
//! between two points is best taken as `(start_b - start_a) + (disp_b - disp_a)`, which
//! [`PointsMut::offset`] does. Between steps the displacement slots hold the velocity.

use std::ops::Range;

use crate::column::Column;
use crate::error::CoreError;
use crate::math::{Vec2, is_finite};
use crate::snapshot::{StateReader, StateWriter};

/// How heavy a point is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mass {
    /// A point that moves under forces and constraints, with this mass in kilograms (> 0).
    Dynamic(f32),
    /// An immovable point: inverse mass 0. Gravity, forces and constraints leave it alone;
    /// it moves only by its own velocity (a kinematic anchor) or when its position is set.
    Pinned,
}

impl Mass {
    /// The inverse mass in 1/kg: `1 / kg`, or 0 for a pinned point.
    pub fn inverse(self) -> f32 {
        match self {
            Mass::Dynamic(kg) => 1.0 / kg,
            Mass::Pinned => 0.0,
        }
    }

    fn check(self, index: usize) -> Result<f32, CoreError> {
        match self {
            Mass::Dynamic(kg) if kg.is_finite() && kg > 0.0 && (1.0 / kg).is_finite() => {
                Ok(1.0 / kg)
            }
            Mass::Dynamic(kg) => Err(CoreError::InvalidMass { index, mass: kg }),
            Mass::Pinned => Ok(0.0),
        }
    }
}

/// A description of one point, for [`Points::add`].
///
/// ```
/// use verlet_core::{Point, math::vec2};
/// let bob = Point::new(vec2(0.0, -1.0)).with_mass(2.0).with_radius(0.05);
/// let anchor = Point::new(vec2(0.0, 0.0)).pinned();
/// # let _ = (bob, anchor);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Position in m.
    pub position: Vec2,
    /// Velocity in m/s at the moment the point is added.
    pub velocity: Vec2,
    /// Mass, or pinned.
    pub mass: Mass,
    /// Collision radius in m (>= 0); 0 collides as a bare point.
    pub radius: f32,
}

impl Point {
    /// A point of 1 kg at rest at `position`, with radius 0.
    pub fn new(position: Vec2) -> Self {
        Point {
            position,
            velocity: Vec2::zeros(),
            mass: Mass::Dynamic(1.0),
            radius: 0.0,
        }
    }

    /// The same point with mass `kg` (kg, > 0).
    pub fn with_mass(mut self, kg: f32) -> Self {
        self.mass = Mass::Dynamic(kg);
        self
    }

    /// The same point, pinned (inverse mass 0).
    pub fn pinned(mut self) -> Self {
        self.mass = Mass::Pinned;
        self
    }

    /// The same point with collision radius `radius` (m, >= 0).
    pub fn with_radius(mut self, radius: f32) -> Self {
        self.radius = radius;
        self
    }

    /// The same point with initial velocity `velocity` (m/s).
    pub fn with_velocity(mut self, velocity: Vec2) -> Self {
        self.velocity = velocity;
        self
    }

    /// Checks every field; returns the inverse mass.
    fn validate(&self, index: usize) -> Result<f32, CoreError> {
        check_vector("position", index, self.position)?;
        check_vector("velocity", index, self.velocity)?;
        check_radius(index, self.radius)?;
        self.mass.check(index)
    }
}

fn check_vector(what: &'static str, index: usize, v: Vec2) -> Result<(), CoreError> {
    if is_finite(v) {
        Ok(())
    } else {
        Err(CoreError::NonFiniteVector {
            what,
            index,
            x: v.x,
            y: v.y,
        })
    }
}

fn check_radius(index: usize, radius: f32) -> Result<(), CoreError> {
    if radius.is_finite() && radius >= 0.0 {
        Ok(())
    } else {
        Err(CoreError::InvalidRadius { index, radius })
    }
}

/// Read access to every slice of a point storage. All slices have the same length.
#[derive(Debug, Clone, Copy)]
pub struct PointSlices<'a> {
    /// Position x (m).
    pub x: &'a [f32],
    /// Position y (m).
    pub y: &'a [f32],
    /// Velocity x (m/s); the displacement x (m) while a substep is being solved.
    pub vx: &'a [f32],
    /// Velocity y (m/s); the displacement y (m) while a substep is being solved.
    pub vy: &'a [f32],
    /// Inverse mass (1/kg); 0 for pinned points.
    pub inv_mass: &'a [f32],
    /// Collision radius (m).
    pub radius: &'a [f32],
    /// Accumulated force x (N) for the next step.
    pub fx: &'a [f32],
    /// Accumulated force y (N) for the next step.
    pub fy: &'a [f32],
    /// The part of position x below `f32` resolution, carried from one commit to the next
    /// (m); see the module docs.
    pub rx: &'a [f32],
    /// The part of position y below `f32` resolution (m).
    pub ry: &'a [f32],
}

impl PointSlices<'_> {
    /// The number of points.
    #[inline]
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no points.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Position of point `i` (m). Panics if `i` is out of range.
    #[inline]
    pub fn position(&self, i: usize) -> Vec2 {
        Vec2::new(self.x[i], self.y[i])
    }

    /// Velocity of point `i` (m/s) between steps. Panics if `i` is out of range.
    #[inline]
    pub fn velocity(&self, i: usize) -> Vec2 {
        Vec2::new(self.vx[i], self.vy[i])
    }
}

/// Write access to every slice of a point storage, disjoint borrows handed out in one call.
#[derive(Debug)]
pub struct PointSlicesMut<'a> {
    /// Position x (m).
    pub x: &'a mut [f32],
    /// Position y (m).
    pub y: &'a mut [f32],
    /// Velocity x (m/s); the displacement x (m) while a substep is being solved.
    pub vx: &'a mut [f32],
    /// Velocity y (m/s); the displacement y (m) while a substep is being solved.
    pub vy: &'a mut [f32],
    /// Inverse mass (1/kg).
    pub inv_mass: &'a mut [f32],
    /// Collision radius (m).
    pub radius: &'a mut [f32],
    /// Accumulated force x (N).
    pub fx: &'a mut [f32],
    /// Accumulated force y (N).
    pub fy: &'a mut [f32],
    /// The part of position x below `f32` resolution (m).
    pub rx: &'a mut [f32],
    /// The part of position y below `f32` resolution (m).
    pub ry: &'a mut [f32],
}

impl<'a> PointSlicesMut<'a> {
    /// The number of points: the shortest slice, should an implementation hand out slices
    /// of different lengths.
    #[inline]
    pub fn len(&self) -> usize {
        [
            self.x.len(),
            self.y.len(),
            self.vx.len(),
            self.vy.len(),
            self.inv_mass.len(),
            self.radius.len(),
            self.fx.len(),
            self.fy.len(),
            self.rx.len(),
            self.ry.len(),
        ]
        .into_iter()
        .min()
        .unwrap_or(0)
    }

    /// Whether there are no points.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Splits every slice at `mid` (clamped to the length): points `..mid` and `mid..`.
    #[inline]
    pub fn split_at(self, mid: usize) -> (Self, Self) {
        let n = self.len();
        let mid = mid.min(n);
        let cut = |v: &'a mut [f32]| v[..n].split_at_mut(mid);
        let (x0, x1) = cut(self.x);
        let (y0, y1) = cut(self.y);
        let (vx0, vx1) = cut(self.vx);
        let (vy0, vy1) = cut(self.vy);
        let (w0, w1) = cut(self.inv_mass);
        let (r0, r1) = cut(self.radius);
        let (fx0, fx1) = cut(self.fx);
        let (fy0, fy1) = cut(self.fy);
        let (rx0, rx1) = cut(self.rx);
        let (ry0, ry1) = cut(self.ry);
        let part = |x, y, vx, vy, inv_mass, radius, fx, fy, rx, ry| PointSlicesMut {
            x,
            y,
            vx,
            vy,
            inv_mass,
            radius,
            fx,
            fy,
            rx,
            ry,
        };
        (
            part(x0, y0, vx0, vy0, w0, r0, fx0, fy0, rx0, ry0),
            part(x1, y1, vx1, vy1, w1, r1, fx1, fy1, rx1, ry1),
        )
    }
}

/// Slices of a storage are a storage of their own: the integrator and the stages run over
/// part of the points through them ([`PointSlicesMut::split_at`]).
impl PointStorage for PointSlicesMut<'_> {
    #[inline]
    fn len(&self) -> usize {
        PointSlicesMut::len(self)
    }

    #[inline]
    fn slices(&self) -> PointSlices<'_> {
        PointSlices {
            x: self.x,
            y: self.y,
            vx: self.vx,
            vy: self.vy,
            inv_mass: self.inv_mass,
            radius: self.radius,
            fx: self.fx,
            fy: self.fy,
            rx: self.rx,
            ry: self.ry,
        }
    }

    #[inline]
    fn slices_mut(&mut self) -> PointSlicesMut<'_> {
        PointSlicesMut {
            x: self.x,
            y: self.y,
            vx: self.vx,
            vy: self.vy,
            inv_mass: self.inv_mass,
            radius: self.radius,
            fx: self.fx,
            fy: self.fy,
            rx: self.rx,
            ry: self.ry,
        }
    }
}

/// Storage of point masses as structure of arrays.
///
/// One borrow hands out all slices at once, disjoint, so a solver can read inverse masses
/// while it writes positions. [`Points`] is the storage verlet ships; a game that already
/// keeps its particles in arrays of its own can implement this trait and drive the
/// integrator and every solver stage over them.
pub trait PointStorage {
    /// The number of points.
    fn len(&self) -> usize;

    /// Whether the storage holds no points.
    #[inline]
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// All slices, read-only. Each has `len()` elements.
    fn slices(&self) -> PointSlices<'_>;

    /// All slices, writable. Each has `len()` elements.
    fn slices_mut(&mut self) -> PointSlicesMut<'_>;
}

impl<T: PointStorage + ?Sized> PointStorage for &mut T {
    #[inline]
    fn len(&self) -> usize {
        (**self).len()
    }

    #[inline]
    fn slices(&self) -> PointSlices<'_> {
        (**self).slices()
    }

    #[inline]
    fn slices_mut(&mut self) -> PointSlicesMut<'_> {
        (**self).slices_mut()
    }
}

/// The point storage verlet ships: ten `f32` arrays, 40 bytes per point.
///
/// Points are only ever appended, so an index, once handed out, names the same point for
/// the storage's life. Every mutation validates its input and leaves the storage unchanged
/// when it returns an error.
///
/// ```
/// use verlet_core::{Point, Points, math::vec2};
/// let mut points = Points::new();
/// let anchor = points.add(Point::new(vec2(0.0, 2.0)).pinned())?;
/// let bob = points.add(Point::new(vec2(1.0, 2.0)).with_mass(0.5))?;
/// assert_eq!(points.inverse_mass(bob), Some(2.0));
/// assert_eq!(points.inverse_mass(anchor), Some(0.0));
/// assert!(points.add(Point::new(vec2(f32::NAN, 0.0))).is_err());
/// assert_eq!(points.len(), 2);
/// # Ok::<(), verlet_core::CoreError>(())
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Points {
    x: Column,
    y: Column,
    vx: Column,
    vy: Column,
    inv_mass: Column,
    radius: Column,
    fx: Column,
    fy: Column,
    rx: Column,
    ry: Column,
}

/// The largest number of points one storage holds: indices are stored as `u32`.
pub const MAX_POINTS: usize = u32::MAX as usize;

impl Points {
    /// An empty storage.
    pub fn new() -> Self {
        Self::default()
    }

    /// An empty storage with room for `n` points before it reallocates.
    pub fn with_capacity(n: usize) -> Self {
        let v = || Column::with_capacity(n);
        Points {
            x: v(),
            y: v(),
            vx: v(),
            vy: v(),
            inv_mass: v(),
            radius: v(),
            fx: v(),
            fy: v(),
            rx: v(),
            ry: v(),
        }
    }

    /// The number of points.
    #[inline]
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no points.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Writes every column of every point (positions, velocities, inverse masses, radii,
    /// accumulated forces, the parts of positions below `f32` resolution), bit for bit, for
    /// a snapshot
    /// ([`crate::snapshot`]).
    pub fn save_state(&self, out: &mut StateWriter) {
        out.u64(self.len() as u64);
        for c in self.column_slices() {
            out.f32s(c);
        }
    }

    /// Reads back what [`save_state`](Points::save_state) wrote, onto as many points. A
    /// state of another number of points, or with a value no point may hold (a position
    /// that is not finite, a negative inverse mass or radius), is refused; the columns
    /// read before the refusal keep what was read, and the caller restores them.
    pub fn load_state(&mut self, input: &mut StateReader<'_>) -> Result<(), CoreError> {
        let n = input.u64("the number of points")?;
        if n != self.len() as u64 {
            return Err(CoreError::BadState {
                what: "points".into(),
                why: format!("{n} points where the world has {}", self.len()),
            });
        }
        const NAMES: [&str; 10] = [
            "x",
            "y",
            "vx",
            "vy",
            "inverse mass",
            "radius",
            "fx",
            "fy",
            "rx",
            "ry",
        ];
        for (name, c) in NAMES.into_iter().zip(self.columns()) {
            input.f32s_into(name, c)?;
            let sign_free = matches!(name, "inverse mass" | "radius");
            if let Some(bad) = c
                .iter()
                .find(|v| !v.is_finite() || (sign_free && **v < 0.0))
            {
                return Err(CoreError::BadState {
                    what: format!("point {name}s"),
                    why: format!("{bad} is not a value a point may hold"),
                });
            }
        }
        Ok(())
    }

    /// Every column, read-only, in the order of [`Points::columns`].
    fn column_slices(&self) -> [&[f32]; 10] {
        [
            &self.x,
            &self.y,
            &self.vx,
            &self.vy,
            &self.inv_mass,
            &self.radius,
            &self.fx,
            &self.fy,
            &self.rx,
            &self.ry,
        ]
    }

    /// Adds a point and returns its index.
    ///
    /// Rejected, with nothing added: a non-finite position or velocity, a mass that is not
    /// finite and > 0 (pin the point instead), a negative or non-finite radius.
    pub fn add(&mut self, point: Point) -> Result<usize, CoreError> {
        let index = self.len();
        if index >= MAX_POINTS {
            return Err(CoreError::TooManyPoints { max: MAX_POINTS });
        }
        let w = point.validate(index)?;
        self.try_reserve(1)?;
        self.push(point, w);
        Ok(index)
    }

    /// Adds every point of `points`, or none of them: on the first invalid point the
    /// storage is left as it was. Returns the range of indices given to the new points.
    pub fn add_all(&mut self, points: &[Point]) -> Result<Range<usize>, CoreError> {
        let start = self.len();
        if start.saturating_add(points.len()) > MAX_POINTS {
            return Err(CoreError::TooManyPoints { max: MAX_POINTS });
        }
        for (k, p) in points.iter().enumerate() {
            p.validate(start + k)?;
        }
        self.try_reserve(points.len())?;
        for p in points {
            self.push(*p, p.mass.inverse());
        }
        Ok(start..self.len())
    }

    /// Every column, for what is done to all of them alike.
    fn columns(&mut self) -> [&mut Column; 10] {
        [
            &mut self.x,
            &mut self.y,
            &mut self.vx,
            &mut self.vy,
            &mut self.inv_mass,
            &mut self.radius,
            &mut self.fx,
            &mut self.fy,
            &mut self.rx,
            &mut self.ry,
        ]
    }

    /// Reserves room for `additional` more points, or returns
    /// [`CoreError::OutOfMemory`] when the allocator cannot give it (some columns may then
    /// have grown; the points are unchanged). [`add`](Self::add) and
    /// [`add_all`](Self::add_all) reserve this way, so a request too large to meet is an
    /// error, not an abort.
    pub fn try_reserve(&mut self, additional: usize) -> Result<(), CoreError> {
        for v in self.columns() {
            v.try_reserve(additional)
                .map_err(|_| CoreError::OutOfMemory {
                    what: "points",
                    count: additional,
                })?;
        }
        Ok(())
    }

    /// Reserves room for `additional` more points; aborts, as `Vec::reserve` does, when the
    /// allocator cannot give it (see [`try_reserve`](Self::try_reserve)).
    pub fn reserve(&mut self, additional: usize) {
        for v in self.columns() {
            v.reserve(additional);
        }
    }

    fn push(&mut self, p: Point, w: f32) {
        self.x.push(p.position.x);
        self.y.push(p.position.y);
        self.vx.push(p.velocity.x);
        self.vy.push(p.velocity.y);
        self.inv_mass.push(w);
        self.radius.push(p.radius);
        self.fx.push(0.0);
        self.fy.push(0.0);
        self.rx.push(0.0);
        self.ry.push(0.0);
    }

    /// Removes every point from index `len` on. Indices below `len` are untouched; used to
    /// undo a partly built body.
    pub fn truncate(&mut self, len: usize) {
        for v in self.columns() {
            v.truncate(len);
        }
    }

    fn check_index(&self, index: usize) -> Result<(), CoreError> {
        if index < self.len() {
            Ok(())
        } else {
            Err(CoreError::PointOutOfRange {
                what: "the call".into(),
                index,
                len: self.len(),
            })
        }
    }

    /// Position of point `i` in m, or `None` if there is no such point.
    pub fn position(&self, i: usize) -> Option<Vec2> {
        Some(Vec2::new(*self.x.get(i)?, self.y[i]))
    }

    /// Velocity of point `i` in m/s: the mean velocity over the last substep (the initial
    /// velocity before the first step), or `None` if there is no such point.
    pub fn velocity(&self, i: usize) -> Option<Vec2> {
        Some(Vec2::new(*self.vx.get(i)?, self.vy[i]))
    }

    /// Inverse mass of point `i` in 1/kg (0 when pinned), or `None` if there is no such point.
    pub fn inverse_mass(&self, i: usize) -> Option<f32> {
        self.inv_mass.get(i).copied()
    }

    /// Collision radius of point `i` in m, or `None` if there is no such point.
    pub fn radius(&self, i: usize) -> Option<f32> {
        self.radius.get(i).copied()
    }

    /// The force accumulated on point `i` for the next step, in N.
    pub fn force(&self, i: usize) -> Option<Vec2> {
        Some(Vec2::new(*self.fx.get(i)?, self.fy[i]))
    }

    /// The mean position (m) of the points in `range`, such as a body's range from the
    /// scene builders, or `None` if the range is empty or runs past the last point.
    pub fn centroid(&self, range: std::ops::Range<usize>) -> Option<Vec2> {
        let (x, y) = (self.x.get(range.clone())?, self.y.get(range)?);
        if x.is_empty() {
            return None;
        }
        let n = x.len() as f32;
        Some(Vec2::new(
            x.iter().sum::<f32>() / n,
            y.iter().sum::<f32>() / n,
        ))
    }

    /// Every position, in index order.
    pub fn positions(&self) -> impl ExactSizeIterator<Item = Vec2> + '_ {
        self.x
            .iter()
            .zip(self.y.iter())
            .map(|(&x, &y)| Vec2::new(x, y))
    }

    /// Moves point `i` to `position` (m), keeping its velocity.
    pub fn set_position(&mut self, i: usize, position: Vec2) -> Result<(), CoreError> {
        self.check_index(i)?;
        check_vector("position", i, position)?;
        self.x[i] = position.x;
        self.y[i] = position.y;
        self.rx[i] = 0.0;
        self.ry[i] = 0.0;
        Ok(())
    }

    /// Sets the velocity of point `i` (m/s). A pinned point with a velocity moves along it
    /// kinematically, untouched by forces and constraints.
    pub fn set_velocity(&mut self, i: usize, velocity: Vec2) -> Result<(), CoreError> {
        self.check_index(i)?;
        check_vector("velocity", i, velocity)?;
        self.vx[i] = velocity.x;
        self.vy[i] = velocity.y;
        Ok(())
    }

    /// Sets the mass of point `i`, or pins it.
    pub fn set_mass(&mut self, i: usize, mass: Mass) -> Result<(), CoreError> {
        self.check_index(i)?;
        self.inv_mass[i] = mass.check(i)?;
        Ok(())
    }

    /// Sets the collision radius of point `i` (m, >= 0).
    pub fn set_radius(&mut self, i: usize, radius: f32) -> Result<(), CoreError> {
        self.check_index(i)?;
        check_radius(i, radius)?;
        self.radius[i] = radius;
        Ok(())
    }

    /// Adds `force` (N) to point `i` for the next step; the world clears forces after each
    /// step. A pinned point ignores forces.
    ///
    /// The integrator samples forces at its kicks (leapfrog), so a force held for one step
    /// of `dt` delivers the impulse `F (dt - h/2)` with `h` the substep: the last half kick
    /// belongs to the next step. A force applied every step is delivered in full; for a
    /// one-off push use [`apply_impulse`](Self::apply_impulse).
    pub fn apply_force(&mut self, i: usize, force: Vec2) -> Result<(), CoreError> {
        self.check_index(i)?;
        check_vector("force", i, force)?;
        let (fx, fy) = (self.fx[i] + force.x, self.fy[i] + force.y);
        check_vector("force", i, Vec2::new(fx, fy))?;
        self.fx[i] = fx;
        self.fy[i] = fy;
        Ok(())
    }

    /// Changes the velocity of point `i` at once by `impulse * inverse mass` (`impulse` in
    /// N s). A pinned point ignores impulses.
    pub fn apply_impulse(&mut self, i: usize, impulse: Vec2) -> Result<(), CoreError> {
        self.check_index(i)?;
        check_vector("impulse", i, impulse)?;
        let w = self.inv_mass[i];
        let v = Vec2::new(self.vx[i] + impulse.x * w, self.vy[i] + impulse.y * w);
        check_vector("velocity", i, v)?;
        self.vx[i] = v.x;
        self.vy[i] = v.y;
        Ok(())
    }

    /// Sets every accumulated force to zero.
    pub fn clear_forces(&mut self) {
        self.fx.fill(0.0);
        self.fy.fill(0.0);
    }

    /// Total mass in kg of the dynamic points (pinned points have no finite mass).
    pub fn total_mass(&self) -> f64 {
        self.inv_mass
            .iter()
            .filter(|&&w| w > 0.0)
            .map(|&w| 1.0 / w as f64)
            .sum()
    }
}

impl PointStorage for Points {
    #[inline]
    fn len(&self) -> usize {
        self.x.len()
    }

    #[inline]
    fn slices(&self) -> PointSlices<'_> {
        PointSlices {
            x: &self.x,
            y: &self.y,
            vx: &self.vx,
            vy: &self.vy,
            inv_mass: &self.inv_mass,
            radius: &self.radius,
            fx: &self.fx,
            fy: &self.fy,
            rx: &self.rx,
            ry: &self.ry,
        }
    }

    #[inline]
    fn slices_mut(&mut self) -> PointSlicesMut<'_> {
        PointSlicesMut {
            x: &mut self.x,
            y: &mut self.y,
            vx: &mut self.vx,
            vy: &mut self.vy,
            inv_mass: &mut self.inv_mass,
            radius: &mut self.radius,
            fx: &mut self.fx,
            fy: &mut self.fy,
            rx: &mut self.rx,
            ry: &mut self.ry,
        }
    }
}

/// The view a solver stage works through during a substep (see the module docs).
///
/// Per point: where it started the substep (read-only), how far it has moved since
/// (writable), its inverse mass and radius. A stage moves a point by changing its
/// displacement: [`translate`](Self::translate) or [`set_position`](Self::set_position).
///
/// The accessors index the slices and panic on an index out of range, as slice indexing
/// does; a stage's indices are validated when it is added to a world
/// ([`Stage::validate`](crate::Stage::validate)), so a validated stage never hits that.
#[derive(Debug)]
pub struct PointsMut<'a> {
    start_x: &'a [f32],
    start_y: &'a [f32],
    resid_x: &'a [f32],
    resid_y: &'a [f32],
    disp_x: &'a mut [f32],
    disp_y: &'a mut [f32],
    inv_mass: &'a [f32],
    radius: &'a [f32],
}

/// The raw slices behind a [`PointsMut`], for kernels that loop over them directly.
/// All have the same length.
#[derive(Debug)]
pub struct PointsParts<'a> {
    /// Substep start x (m), rounded to `f32`.
    pub start_x: &'a [f32],
    /// Substep start y (m), rounded to `f32`.
    pub start_y: &'a [f32],
    /// What rounding left out of the start x (m): the true start is `start + resid`. The
    /// displacement already includes it, so `start + disp` is the current position.
    pub resid_x: &'a [f32],
    /// What rounding left out of the start y (m).
    pub resid_y: &'a [f32],
    /// Displacement x since the start (m).
    pub disp_x: &'a mut [f32],
    /// Displacement y since the start (m).
    pub disp_y: &'a mut [f32],
    /// Inverse mass (1/kg).
    pub inv_mass: &'a [f32],
    /// Radius (m).
    pub radius: &'a [f32],
}

impl<'a> PointsMut<'a> {
    /// The solver view over a storage's slices, reading the velocity slots as displacements.
    /// Used by the step protocol ([`crate::integrate`]); slices are cut to the shortest.
    #[inline]
    pub fn from_slices(s: PointSlicesMut<'a>) -> Self {
        let n = s.len();
        PointsMut {
            start_x: &s.x[..n],
            start_y: &s.y[..n],
            resid_x: &s.rx[..n],
            resid_y: &s.ry[..n],
            disp_x: &mut s.vx[..n],
            disp_y: &mut s.vy[..n],
            inv_mass: &s.inv_mass[..n],
            radius: &s.radius[..n],
        }
    }

    /// The number of points.
    #[inline]
    pub fn len(&self) -> usize {
        self.start_x.len()
    }

    /// Whether there are no points.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.start_x.is_empty()
    }

    /// Inverse mass of point `i` (1/kg).
    #[inline]
    pub fn inv_mass(&self, i: usize) -> f32 {
        self.inv_mass[i]
    }

    /// Radius of point `i` (m).
    #[inline]
    pub fn radius(&self, i: usize) -> f32 {
        self.radius[i]
    }

    /// Where point `i` was at the start of the substep (m): the previous position.
    #[inline]
    pub fn start(&self, i: usize) -> Vec2 {
        Vec2::new(self.start_x[i], self.start_y[i])
    }

    /// How far point `i` has moved since the start of the substep (m).
    #[inline(always)]
    pub fn displacement(&self, i: usize) -> Vec2 {
        Vec2::new(self.disp_x[i], self.disp_y[i])
    }

    /// The current position of point `i` (m): start plus displacement.
    #[inline]
    pub fn position(&self, i: usize) -> Vec2 {
        Vec2::new(
            self.start_x[i] + self.disp_x[i],
            self.start_y[i] + self.disp_y[i],
        )
    }

    /// `position(to) - position(from)`, computed as the difference of starts plus the
    /// difference of displacements, which keeps full precision far from the origin.
    #[inline(always)]
    pub fn offset(&self, from: usize, to: usize) -> Vec2 {
        Vec2::new(
            (self.start_x[to] - self.start_x[from]) + (self.disp_x[to] - self.disp_x[from]),
            (self.start_y[to] - self.start_y[from]) + (self.disp_y[to] - self.disp_y[from]),
        )
    }

    /// [`offset`](Self::offset) from `from` to each of `to`, the same bits, with one
    /// bounds check for the three points instead of one for each of their sixteen reads:
    /// for a loop that measures a point against an edge many times a substep.
    ///
    /// # Panics
    ///
    /// If any of the points is out of range, as `offset` does.
    #[inline(always)]
    pub fn offsets(&self, from: usize, to: [usize; 2]) -> [Vec2; 2] {
        let n = self.start_x.len();
        let (sx, sy) = (&self.start_x[..n], &self.start_y[..n]);
        let (dx, dy) = (&self.disp_x[..n], &self.disp_y[..n]);
        let ([t, u], f) = (to, from);
        assert!(f < n && t < n && u < n, "a point out of range");
        [
            Vec2::new(
                (sx[t] - sx[f]) + (dx[t] - dx[f]),
                (sy[t] - sy[f]) + (dy[t] - dy[f]),
            ),
            Vec2::new(
                (sx[u] - sx[f]) + (dx[u] - dx[f]),
                (sy[u] - sy[f]) + (dy[u] - dy[f]),
            ),
        ]
    }

    /// `start(to) - start(from)`: the vector between two points at the start of the
    /// substep, the commit residuals included so it is exact far from the origin too.
    #[inline(always)]
    pub fn start_offset(&self, from: usize, to: usize) -> Vec2 {
        Vec2::new(
            (self.start_x[to] - self.start_x[from]) + (self.resid_x[to] - self.resid_x[from]),
            (self.start_y[to] - self.start_y[from]) + (self.resid_y[to] - self.resid_y[from]),
        )
    }

    /// Moves point `i` by `delta` (m).
    #[inline(always)]
    pub fn translate(&mut self, i: usize, delta: Vec2) {
        self.disp_x[i] += delta.x;
        self.disp_y[i] += delta.y;
    }

    /// Places point `i` at `position` (m).
    #[inline]
    pub fn set_position(&mut self, i: usize, position: Vec2) {
        self.disp_x[i] = position.x - self.start_x[i];
        self.disp_y[i] = position.y - self.start_y[i];
    }

    /// Sets the displacement of point `i` since the start of the substep (m).
    #[inline]
    pub fn set_displacement(&mut self, i: usize, displacement: Vec2) {
        self.disp_x[i] = displacement.x;
        self.disp_y[i] = displacement.y;
    }

    /// The raw slices, for kernels that loop over them.
    #[inline]
    pub fn parts(&mut self) -> PointsParts<'_> {
        PointsParts {
            start_x: self.start_x,
            start_y: self.start_y,
            resid_x: self.resid_x,
            resid_y: self.resid_y,
            disp_x: self.disp_x,
            disp_y: self.disp_y,
            inv_mass: self.inv_mass,
            radius: self.radius,
        }
    }
}

/// The view a stage works through after a substep is committed, for velocity-level work
/// such as restitution and friction: committed positions (read-only), velocities
/// (writable), inverse masses and radii. Indexing panics out of range, as in [`PointsMut`].
#[derive(Debug)]
pub struct VelocitiesMut<'a> {
    x: &'a [f32],
    y: &'a [f32],
    vx: &'a mut [f32],
    vy: &'a mut [f32],
    inv_mass: &'a [f32],
    radius: &'a [f32],
}

impl<'a> VelocitiesMut<'a> {
    /// The velocity view over a storage's slices; slices are cut to the shortest.
    #[inline]
    pub fn from_slices(s: PointSlicesMut<'a>) -> Self {
        let n = s.len();
        VelocitiesMut {
            x: &s.x[..n],
            y: &s.y[..n],
            vx: &mut s.vx[..n],
            vy: &mut s.vy[..n],
            inv_mass: &s.inv_mass[..n],
            radius: &s.radius[..n],
        }
    }

    /// The number of points.
    #[inline]
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no points.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Position of point `i` (m).
    #[inline]
    pub fn position(&self, i: usize) -> Vec2 {
        Vec2::new(self.x[i], self.y[i])
    }

    /// Velocity of point `i` over the substep just committed (m/s).
    #[inline]
    pub fn velocity(&self, i: usize) -> Vec2 {
        Vec2::new(self.vx[i], self.vy[i])
    }

    /// Sets the velocity of point `i` (m/s).
    #[inline]
    pub fn set_velocity(&mut self, i: usize, v: Vec2) {
        self.vx[i] = v.x;
        self.vy[i] = v.y;
    }

    /// Inverse mass of point `i` (1/kg).
    #[inline]
    pub fn inv_mass(&self, i: usize) -> f32 {
        self.inv_mass[i]
    }

    /// Radius of point `i` (m).
    #[inline]
    pub fn radius(&self, i: usize) -> f32 {
        self.radius[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec2;

    #[test]
    fn rejected_adds_leave_the_storage_unchanged() {
        let mut p = Points::new();
        p.add(Point::new(vec2(1.0, 2.0))).unwrap();
        let before = p.clone();
        let bad = [
            Point::new(vec2(f32::INFINITY, 0.0)),
            Point::new(vec2(0.0, 0.0)).with_velocity(vec2(0.0, f32::NAN)),
            Point::new(vec2(0.0, 0.0)).with_mass(0.0),
            Point::new(vec2(0.0, 0.0)).with_mass(-1.0),
            Point::new(vec2(0.0, 0.0)).with_mass(1e-45),
            Point::new(vec2(0.0, 0.0)).with_radius(-0.1),
        ];
        for b in bad {
            assert!(p.add(b).is_err(), "{b:?} accepted");
            assert!(p.add_all(&[Point::new(vec2(0.0, 0.0)), b]).is_err());
            assert_eq!(p, before);
        }
        assert!(matches!(
            p.add(Point::new(vec2(0.0, 0.0)).with_mass(0.0)),
            Err(CoreError::InvalidMass { index: 1, .. })
        ));
    }

    #[test]
    fn centroid_is_the_mean_of_a_range_and_none_outside_the_points() {
        let mut p = Points::new();
        for q in [
            vec2(0.0, 0.0),
            vec2(2.0, 1.0),
            vec2(4.0, -4.0),
            vec2(9.0, 9.0),
        ] {
            p.add(Point::new(q)).unwrap();
        }
        assert_eq!(p.centroid(0..3), Some(vec2(2.0, -1.0)));
        assert_eq!(p.centroid(3..4), Some(vec2(9.0, 9.0)));
        assert_eq!(p.centroid(2..2), None);
        assert_eq!(p.centroid(2..5), None);
    }

    #[test]
    fn setters_validate_and_leave_state_alone_on_error() {
        let mut p = Points::new();
        let i = p.add(Point::new(vec2(0.0, 0.0))).unwrap();
        let before = p.clone();
        assert!(p.set_position(i, vec2(f32::NAN, 0.0)).is_err());
        assert!(p.set_velocity(5, vec2(0.0, 0.0)).is_err());
        assert!(p.set_mass(i, Mass::Dynamic(f32::INFINITY)).is_err());
        assert!(p.set_radius(i, f32::NAN).is_err());
        assert!(p.apply_force(i, vec2(f32::MAX, 0.0)).is_ok());
        let after_one = p.clone();
        assert!(
            p.apply_force(i, vec2(f32::MAX, 0.0)).is_err(),
            "overflowing sum accepted"
        );
        assert_eq!(p, after_one);
        p.clear_forces();
        assert_eq!(p, before);
    }

    #[test]
    fn offset_keeps_precision_far_from_the_origin() {
        let mut p = Points::new();
        p.add(Point::new(vec2(1000.0, 0.0))).unwrap();
        p.add(Point::new(vec2(1000.0, 0.0))).unwrap();
        let s = p.slices_mut();
        s.vx[0] = 1.0e-6;
        s.vx[1] = 3.0e-6;
        let view = PointsMut::from_slices(s);
        // position() rounds to the 61 um grid at 1 km; offset() does not.
        assert_eq!(view.position(1).x - view.position(0).x, 0.0);
        assert!((view.offset(0, 1).x - 2.0e-6).abs() < 1e-12);
    }
}
