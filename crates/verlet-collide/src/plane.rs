//! Collision of points against signed-distance planes.
//!
//! A plane is `n . p = offset` with unit normal `n`; a point of radius `r` at `p` penetrates
//! by `r - (n . p - offset)` when that is positive. A plane bounds a half-space, so it is
//! its own continuous collision detection: a point that crossed it during a substep, however
//! fast, is behind it at the end and is pushed back out along `n`. Friction and restitution
//! are the shared contact rules of [`crate::contact`].
//!
//! Each substep begins by listing the points near each plane (within their radius plus
//! their displacement plus the margin); the iterations then resolve only those pairs, so a
//! plane far from most points costs one dot product per point per substep.

use verlet_core::island::{Couplings, SleepMask, Sleeping};
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{
    CoreError, Held, Phase, PointSlices, PointsMut, Stage, StepContext, Vec2, VelocitiesMut,
    math::{is_finite, try_normalize},
};

use crate::contact::{Contact, ContactLog, Contacts, Sliding, Touch};
use crate::error::{CollideError, first_non_finite};
use crate::material::Material;
use crate::{DEFAULT_MARGIN, check_distance};

/// A half-plane boundary `n . p = offset`; the free side is where `n . p > offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    normal: Vec2,
    offset: f32,
}

impl Plane {
    /// The plane through `point` (m) with normal `normal` (any non-zero length; it is
    /// normalised), the free side being the one `normal` points into.
    pub fn new(normal: Vec2, point: Vec2) -> Result<Self, CollideError> {
        if !is_finite(point) {
            return Err(CollideError::NonFinite {
                what: "plane point",
                value: first_non_finite(point.x, point.y),
            });
        }
        let n = try_normalize(normal).ok_or(CollideError::InvalidNormal {
            x: normal.x,
            y: normal.y,
        })?;
        Ok(Plane {
            normal: n,
            offset: n.dot(&point),
        })
    }

    /// The horizontal ground `y = height`, free side up.
    pub fn ground(height: f32) -> Result<Self, CollideError> {
        Self::new(Vec2::new(0.0, 1.0), Vec2::new(0.0, height))
    }

    /// The unit normal.
    pub fn normal(&self) -> Vec2 {
        self.normal
    }

    /// The offset `n . p` of points on the plane, in m.
    pub fn offset(&self) -> f32 {
        self.offset
    }

    /// The signed distance of `p` from the plane, in m: positive on the free side.
    #[inline]
    pub fn signed_distance(&self, p: Vec2) -> f32 {
        self.normal.dot(&p) - self.offset
    }
}

/// A set of planes that every point collides with, solved as one stage.
///
/// ```
/// use verlet_collide::{Material, Plane, Planes};
/// use verlet_core::math::vec2;
/// let mut planes = Planes::new();
/// let floor = planes.add(Plane::ground(0.0)?, Material::new(0.5)?);
/// let wall = planes.add(Plane::new(vec2(-1.0, 0.0), vec2(10.0, 0.0))?, Material::default());
/// assert_eq!(planes.plane(floor).unwrap().signed_distance(vec2(3.0, 2.0)), 2.0);
/// assert_eq!(planes.plane(wall).unwrap().signed_distance(vec2(3.0, 2.0)), 7.0);
/// # Ok::<(), verlet_collide::CollideError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Planes {
    planes: Vec<Plane>,
    materials: Vec<Material>,
    margin: f32,
    touches: Vec<Touch>,
    sliding: Sliding,
    log: ContactLog,
    /// The points that sleep ([`Stage::set_sleeping`]): left out of the contact tests.
    asleep: SleepMask,
    /// Scratch for finding the substep's touches: each point's reach, and a bit for each
    /// plane it may touch, 32 planes to a word.
    reach: Vec<f32>,
    near: Vec<u32>,
}

impl Default for Planes {
    fn default() -> Self {
        Planes {
            planes: Vec::new(),
            materials: Vec::new(),
            margin: DEFAULT_MARGIN,
            touches: Vec::new(),
            sliding: Sliding::default(),
            log: ContactLog::default(),
            asleep: SleepMask::default(),
            reach: Vec::new(),
            near: Vec::new(),
        }
    }
}

impl Planes {
    /// No planes.
    pub fn new() -> Self {
        Self::default()
    }

    /// The same stage with contact margin `margin` (m, >= 0, default 0.01 m): how far a
    /// constraint may move a point during a substep, beyond the point's own displacement,
    /// and still have its contact with a plane resolved in that substep rather than the next.
    pub fn with_margin(mut self, margin: f32) -> Result<Self, CollideError> {
        self.margin = check_distance("contact margin", margin)?;
        Ok(self)
    }

    /// The number of planes.
    pub fn len(&self) -> usize {
        self.planes.len()
    }

    /// Whether there are no planes.
    pub fn is_empty(&self) -> bool {
        self.planes.is_empty()
    }

    /// Adds a plane and returns its index.
    pub fn add(&mut self, plane: Plane, material: Material) -> usize {
        self.planes.push(plane);
        self.materials.push(material);
        self.planes.len() - 1
    }

    /// Plane `k`.
    pub fn plane(&self, k: usize) -> Option<&Plane> {
        self.planes.get(k)
    }

    /// Replaces plane `k` (to move or tilt it).
    pub fn set_plane(&mut self, k: usize, plane: Plane) -> Result<(), CollideError> {
        let len = self.planes.len();
        *self
            .planes
            .get_mut(k)
            .ok_or(CollideError::PlaneOutOfRange { index: k, len })? = plane;
        Ok(())
    }

    /// The material of plane `k`.
    pub fn material(&self, k: usize) -> Option<&Material> {
        self.materials.get(k)
    }

    /// Replaces the material of plane `k`.
    pub fn set_material(&mut self, k: usize, material: Material) -> Result<(), CollideError> {
        let len = self.materials.len();
        *self
            .materials
            .get_mut(k)
            .ok_or(CollideError::PlaneOutOfRange { index: k, len })? = material;
        Ok(())
    }

    /// The points that touched a plane during the last step, one entry per point and
    /// plane (its deepest), sorted by point then plane. [`Contact::collider`] is the plane's
    /// index. A sleeping point keeps the contacts it had when it fell asleep.
    pub fn contacts(&self) -> Contacts<'_> {
        self.log.all()
    }

    /// The points that touched plane `k` during the last step, by point.
    pub fn contacts_with(&self, k: usize) -> impl Iterator<Item = &Contact> + '_ {
        self.log.with(k as u32)
    }

    /// The planes point `i` touched during the last step, by plane.
    pub fn contacts_of(&self, i: usize) -> &[Contact] {
        self.log.of(i as u32)
    }
}

impl Stage for Planes {
    /// Every point that touched a plane this substep, with the plane's normal.
    fn held_points(&mut self, held: &mut Vec<Held>) {
        let touched = self.touches.iter().filter(|t| t.touched());
        held.extend(touched.map(|t| Held {
            point: t.point,
            normal: self.planes[t.target as usize].normal,
        }));
    }

    /// The planes (moved at run time), how far points have slid and the contacts of the last
    /// step.
    fn save_state(&self, out: &mut StateWriter) -> Result<(), CoreError> {
        let planes: Vec<f32> = self
            .planes
            .iter()
            .flat_map(|p| [p.normal.x, p.normal.y, p.offset])
            .collect();
        out.f32s(&planes);
        self.sliding.save_state(out);
        self.log.save_state(out);
        Ok(())
    }

    fn load_state(&mut self, input: &mut StateReader<'_>, points: usize) -> Result<(), CoreError> {
        let mut v = vec![0.0; 3 * self.planes.len()];
        input.f32s_into("planes", &mut v)?;
        let planes: Vec<Plane> = v
            .chunks_exact(3)
            .map(|p| Plane {
                normal: Vec2::new(p[0], p[1]),
                offset: p[2],
            })
            .collect();
        let unit = |p: &Plane| p.offset.is_finite() && (p.normal.norm_squared() - 1.0).abs() < 1e-4;
        if !planes.iter().all(unit) {
            return Err(CoreError::BadState {
                what: "planes".into(),
                why: "a plane without a finite offset and unit normal".into(),
            });
        }
        self.sliding.load_state(input, points)?;
        self.log.load_state(input, points, self.planes.len())?;
        self.planes = planes;
        Ok(())
    }

    fn name(&self) -> &str {
        "planes"
    }

    fn phase(&self) -> Phase {
        Phase::Contact
    }

    fn has_work(&self) -> bool {
        !self.planes.is_empty()
    }

    fn validate(&self, _point_count: usize) -> Result<(), CoreError> {
        Ok(())
    }

    /// Contacts are with fixed or user-driven geometry: a point is tied to no other.
    fn couple(&self, _: &mut Couplings) -> bool {
        true
    }

    /// Sleeping points are not tested against the planes, and keep the contacts they had
    /// when they fell asleep ([`Planes::contacts`]); edits of the planes wake every body.
    fn set_sleeping(&mut self, sleeping: &Sleeping<'_>) {
        self.asleep.set(sleeping);
        self.log.set_sleeping(&self.asleep);
    }

    fn begin_substep(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        self.log.begin_substep(ctx.substep);
        self.touches.clear();
        self.sliding.resize(points.len());
        let n = points.len();
        let p = points.parts();
        let words = self.planes.len().div_ceil(32);
        let Planes {
            planes,
            margin,
            touches,
            sliding,
            asleep,
            reach,
            near,
            ..
        } = self;
        for run in asleep.awake(n) {
            // The run's points through slices cut to it, with no bound to check.
            let at = run.start;
            let (sx, sy) = (&p.start_x[run.clone()], &p.start_y[run.clone()]);
            let (dx, dy) = (&p.disp_x[run.clone()], &p.disp_y[run.clone()]);
            let (w, r) = (&p.inv_mass[run.clone()], &p.radius[run]);
            let len = w.len();
            // Each point's reach, then each plane's test of every point, in loops without a
            // branch, which the compiler vectorises; then the touches, point by point and
            // each point's planes in order.
            reach.clear();
            // Written out as `Vec2::norm` and `Plane::signed_distance` form them, to the bit.
            let (moves, margin) = (dx.iter().zip(dy), *margin);
            reach.extend(
                (r.iter().zip(moves)).map(|(r, (x, y))| r + (x * x + y * y).sqrt() + margin),
            );
            near.clear();
            near.resize(len * words, 0);
            for (k, plane) in planes.iter().enumerate() {
                let bit = 1u32 << (k % 32);
                let near = &mut near[(k / 32) * len..][..len];
                let (nx, ny, offset) = (plane.normal.x, plane.normal.y, plane.offset);
                let starts = sx.iter().zip(sy);
                let moves = dx.iter().zip(dy);
                let own = w.iter().zip(reach.iter());
                for (m, (((sx, sy), (dx, dy)), (w, reach))) in
                    near.iter_mut().zip(starts.zip(moves).zip(own))
                {
                    let (x, y) = (sx + dx, sy + dy);
                    let hit = (*w > 0.0) & (nx * x + ny * y - offset < *reach);
                    *m |= u32::from(hit) * bit;
                }
            }
            let mut list = |q: usize, word: usize, mut bits: u32| {
                while bits != 0 {
                    let k = word * 32 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let i = at + q;
                    touches.push(Touch::new(i as u32, k as u32, w[q], sliding.get(i)));
                }
            };
            if words == 1 {
                // Up to 32 planes, as nearly always: one word a point, most of them 0.
                for (q, &bits) in near.iter().enumerate().filter(|(_, bits)| **bits != 0) {
                    list(q, 0, bits);
                }
            } else {
                for q in 0..len {
                    for word in 0..words {
                        list(q, word, near[word * len + q]);
                    }
                }
            }
        }
    }

    fn solve(&mut self, points: &mut PointsMut<'_>, ctx: &StepContext) {
        for t in &mut self.touches {
            let (i, k) = (t.point as usize, t.target as usize);
            let plane = &self.planes[k];
            let d = points.displacement(i);
            let depth = points.radius(i) - plane.signed_distance(points.position(i));
            let n = plane.normal;
            t.record(n, depth, n.dot(&d), ctx.inv_dt);
            if depth > 0.0 {
                points.translate(i, t.correction(n, depth, d, &self.materials[k]));
            }
        }
    }

    fn end_substep(&mut self, points: &mut VelocitiesMut<'_>, ctx: &StepContext) {
        for t in &self.touches {
            t.restitute(points, &self.materials[t.target as usize], Vec2::zeros());
        }
        self.sliding.update(&self.touches);
        self.log
            .end_substep(&self.touches, |k| k, ctx.dt, ctx.frame_dt);
    }

    /// The deepest penetration of any point into any plane now, in m.
    fn residual(&self, points: &PointsMut<'_>) -> Option<f32> {
        let mut worst = 0.0f32;
        for plane in &self.planes {
            for i in 0..points.len() {
                if points.inv_mass(i) > 0.0 {
                    worst = worst.max(points.radius(i) - plane.signed_distance(points.position(i)));
                }
            }
        }
        Some(worst)
    }

    /// The deepest penetration of any point into any plane, in m (0 when none touches).
    fn max_error(&self, points: &PointSlices<'_>) -> Option<f32> {
        let mut worst = 0.0f32;
        for plane in &self.planes {
            for i in 0..points.len() {
                if points.inv_mass[i] > 0.0 {
                    worst = worst.max(points.radius[i] - plane.signed_distance(points.position(i)));
                }
            }
        }
        Some(worst)
    }
}
