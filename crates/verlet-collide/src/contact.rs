//! What planes and colliders share: resolving one contact (push-out and friction), the
//! restitution pass, and the log of contacts a game can query.
//!
//! # Friction in position space
//!
//! A contact found during an iteration has a unit normal `n` (out of the surface) and a
//! depth `d` (m). The point is pushed out by `n d`; that correction is, over the substep of
//! length `h`, a normal impulse of `m d / h`. Coulomb's law bounds the tangential impulse
//! by `mu` times the normal one, so in position space the tangential displacement the
//! contact may remove is bounded by `mu d`. The tangential displacement in question is the
//! point's motion *relative to the surface* since the substep began (its displacement
//! minus the displacement of the surface point under it, which is zero for a static
//! surface). Let `t` be that displacement's tangential part:
//!
//! - if `|t| <= mu_s d` the contact holds (static friction): all of `t` is removed, the
//!   point moves with the surface;
//! - otherwise it slides (kinetic friction): `t` shrinks by `mu_k d`, or to zero if that is
//!   more than its length.
//!
//! The bound holds for the substep as a whole, not for each iteration: the stage
//! accumulates, per contact, the normal correction `N` and the tangential correction `T`
//! made so far in the substep, and each iteration moves `T` toward the value that cancels
//! the relative tangential motion, clamped to `mu_s N` (holding) or else to `mu_k N`
//! (sliding) — the accumulated-impulse clamping of sequential-impulse solvers, in
//! position units. Per-iteration clamping would let a constraint that drags a contact
//! point sideways in a later iteration, when the iteration's own normal correction is
//! tiny, make it slip although the substep's total friction is well inside the cone.
//!
//! Kinetic friction is for contacts that are sliding. A contact that was holding and is
//! pushed past the static cone breaks away at `mu_s N` — the friction force is continuous
//! at the moment of breaking — and keeps `mu_s N` until its point has slid
//! [`SLIP_LENGTH`] without gripping again; from then on it gets `mu_k N`, for as long as it
//! keeps sliding. Without that rule a contact overloaded for a moment (the corner of a
//! block of linked points, before its links have spread the load to its neighbours) would
//! drop to the kinetic bound, slip, load its neighbours beyond theirs, and set the whole
//! block sliding on an incline it should grip. With the switch one substep after the
//! breaking away, as it was, a 4 x 2 block on an incline of 0.35 rad with `mu_s` 0.4 and
//! `mu_k` 0.3 held at two iterations a substep and slid off at one, three and four, at any
//! number of substeps: the cone a corner exceeds for a moment depends on how far the links'
//! iterations have spread the load. A block that does slide is at `mu_k N` within its first
//! tenth of a millimetre.
//!
//! This is the rule of the position-based particle solvers (Macklin et al., "Unified
//! Particle Physics for Real-Time Applications", 2014, section 6.1; Müller et al.,
//! "Detailed Rigid Body Simulation with Extended Position Based Dynamics", 2020). It
//! needs no velocity pass, it is exact in the limits that matter — a point resting on an
//! incline is pushed in by `g h^2 cos(theta)` and down the slope by `g h^2 sin(theta)` per
//! substep, so it sticks exactly when `tan(theta) <= mu_s`, and a sliding one decelerates
//! by `mu_k g cos(theta)` — and a kinematic platform carries the points on it because
//! "relative to the surface" includes the surface's own motion.
//!
//! # Restitution at the velocity level
//!
//! A position solver removes the normal velocity of every contact (the point ends the
//! substep on the surface), which is restitution 0. For a bounce the stage records, when a
//! contact first appears in a substep, the normal speed it arrived with (relative to the
//! surface), and after the substep is committed sets the normal velocity to `-e` times
//! that arrival speed, as Müller et al. (2020) do. Arrivals slower than the material's
//! threshold do not bounce, so resting contact does not jitter. A contact that a
//! constraint pulled away from the surface during the substep is left alone.

use verlet_core::CoreError;
use verlet_core::island::SleepMask;
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{Vec2, VelocitiesMut, math::perp};

use crate::material::Material;

/// Within this distance (m) of the surface after the last iteration a contact still
/// counts as touching, for restitution.
pub(crate) const TOUCH_SLOP: f32 = 1e-4;

/// How far (m) a point slides past its static cone, without gripping again, before its
/// contacts take kinetic friction (see the module docs): the slip a corner of a body makes
/// while its links spread a load keeps static friction.
pub const SLIP_LENGTH: f32 = 1e-4;

/// A point touching a plane or collider during the last step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// The point's index.
    pub point: u32,
    /// The index of the plane (in [`Planes`](crate::Planes)) or collider (in
    /// [`Colliders`](crate::Colliders)) it touched.
    pub collider: u32,
    /// The unit contact normal in world space, out of the surface toward the point.
    pub normal: Vec2,
    /// The deepest penetration found during the step, in m, before the solver pushed the
    /// point out (> 0). For a point resting under gravity this is about `g h^2`.
    pub depth: f32,
    /// The normal force of the contact (N), averaged over the step: the normal impulse
    /// the solver gave it over the step's substeps, divided by the step's length. A
    /// point of mass `m` resting on a floor under gravity `g` reports about `m g`.
    pub force: f32,
}

/// A point and a surface close enough to touch during this substep, and what the solver
/// learnt about them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Touch {
    /// The point's index.
    pub point: u32,
    /// The surface's index (a plane, or a collider part).
    pub target: u32,
    /// The normal of the last contact found, world space.
    normal: Vec2,
    /// The deepest penetration found this substep (m); 0 if none.
    depth: f32,
    /// The relative normal velocity (m/s) when the contact first appeared; 0 if it has not.
    arrival: f32,
    /// The signed depth at the last iteration (m): > 0 penetrating, < 0 separated.
    last: f32,
    /// Whether the point began the substep inside the surface (by more than
    /// [`TOUCH_SLOP`]), as a point spawned in a collider or reached by a moving one does.
    began_inside: bool,
    /// The normal correction applied so far this substep (m).
    pushed: f32,
    /// The tangential correction applied so far this substep (m, signed along
    /// `perp(normal)`).
    rubbed: f32,
    /// Whether the point was sliding at the end of the previous substep.
    was_sliding: bool,
    /// Whether friction let it slide at the last iteration, and how far (m, along the
    /// surface) it left the point to slide then.
    slid: bool,
    slip: f32,
    /// The effective inverse mass of the contact (1/kg): the point's, against a fixed
    /// surface; for a contact between two bodies, the sum the correction is shared by.
    pub weight: f32,
}

impl Touch {
    /// A candidate pair that has not touched yet, of effective inverse mass `weight`
    /// (1/kg), of a point that was sliding at the end of the previous substep or not.
    pub fn new(point: u32, target: u32, weight: f32, was_sliding: bool) -> Self {
        Touch {
            point,
            target,
            normal: Vec2::zeros(),
            depth: 0.0,
            arrival: 0.0,
            last: f32::NEG_INFINITY,
            began_inside: false,
            pushed: 0.0,
            rubbed: 0.0,
            was_sliding,
            slid: false,
            slip: 0.0,
            weight,
        }
    }

    /// The correction (m) for a contact of unit normal `n`, depth `depth` (m, > 0), given
    /// the point's displacement `rel` (m) relative to the surface since the substep began:
    /// the push-out plus Coulomb friction, bounded by the normal correction of the whole
    /// substep so far (see the module docs). All vectors in one frame.
    #[inline]
    pub fn correction(&mut self, n: Vec2, depth: f32, rel: Vec2, material: &Material) -> Vec2 {
        self.pushed += depth;
        let push = n * depth;
        if !material.has_friction() {
            return push;
        }
        let tangent = perp(n);
        let wanted = self.rubbed - tangent.dot(&rel);
        let grip = material.static_friction() * self.pushed;
        self.slid = wanted.abs() > grip;
        let rubbed = if !self.slid {
            wanted
        } else if self.was_sliding {
            let limit = material.kinetic_friction() * self.pushed;
            wanted.clamp(-limit, limit)
        } else {
            wanted.clamp(-grip, grip) // breaking away: friction is continuous at mu_s N
        };
        self.slip = (wanted - rubbed).abs();
        let step = rubbed - self.rubbed;
        self.rubbed = rubbed;
        push + tangent * step
    }

    /// Records one iteration's probe: normal `normal` (world), signed depth `depth` (m)
    /// and the point's normal displacement relative to the surface since the substep
    /// began, `along` (m, negative when approaching), in a substep of `1 / inv_dt` s.
    #[inline]
    pub fn record(&mut self, normal: Vec2, depth: f32, along: f32, inv_dt: f32) {
        self.last = depth;
        if depth > 0.0 {
            if self.depth == 0.0 {
                self.arrival = along * inv_dt;
                // Where the point began the substep, to first order: as deep, less what
                // it has moved in since.
                self.began_inside = depth + along > TOUCH_SLOP;
            }
            self.depth = self.depth.max(depth);
            self.normal = normal;
        }
    }

    /// Records an iteration in which the point was clear of the surface.
    #[inline]
    pub fn clear(&mut self) {
        self.last = f32::NEG_INFINITY;
    }

    /// Whether the point penetrated the surface during the substep.
    #[inline]
    pub fn touched(&self) -> bool {
        self.depth > 0.0
    }

    /// The normal impulse (N s) the contact gave over a substep of `h` s.
    #[inline]
    pub fn impulse(&self, h: f32) -> f32 {
        if self.weight > 0.0 {
            self.pushed / (self.weight * h)
        } else {
            0.0
        }
    }

    /// After the substep: the change of the relative normal velocity `vn` (m/s, along the
    /// contact normal) that gives the contact the bounce of `material`, if any.
    #[inline]
    pub fn bounce(&self, vn: f32, material: &Material) -> Option<f32> {
        if !self.touched() || self.last < -TOUCH_SLOP {
            return None;
        }
        let target = if self.arrival < -material.restitution_threshold() {
            -material.restitution() * self.arrival
        } else {
            0.0
        };
        // A point that began the substep inside the surface was pushed out by the whole
        // depth in one substep, which the commit turned into a normal speed of depth / h:
        // a point spawned 0.3 m deep left at 144 m/s at 480 Hz. It keeps only the bounce
        // of the speed it arrived with, so coming out adds no energy.
        (vn < target || (self.began_inside && vn > target)).then_some(target - vn)
    }

    /// After the substep: gives the point the bounce of `material`, `surface` being the
    /// surface's velocity (m/s) at the point.
    #[inline]
    pub fn restitute(&self, v: &mut VelocitiesMut<'_>, material: &Material, surface: Vec2) {
        let i = self.point as usize;
        let vel = v.velocity(i);
        if let Some(dv) = self.bounce(self.normal.dot(&(vel - surface)), material) {
            v.set_velocity(i, vel + self.normal * dv);
        }
    }

    /// The normal of the last contact found (world space).
    #[inline]
    pub fn normal(&self) -> Vec2 {
        self.normal
    }
}

/// Which points were sliding — their friction past the static cone — at the end of the
/// last substep: those get kinetic friction, the others static friction up to the moment
/// they break away (see the module docs).
#[derive(Debug, Clone, Default)]
pub(crate) struct Sliding {
    /// Per point: how far (m) it has slid past its static cone since it last gripped.
    slid: Vec<f32>,
    /// The points whose distance is not zero, so that an update costs what the contacts
    /// cost, not what the world's points do; and scratch for the next list.
    moving: Vec<u32>,
    next: Vec<u32>,
    /// Scratch per point: how far its sliding contacts slipped this substep; NaN for a
    /// point none of whose contacts slid (and between updates).
    now: Vec<f32>,
}

impl Sliding {
    /// Writes how far each point has slid, for a snapshot.
    pub fn save_state(&self, out: &mut StateWriter) {
        let bits: Vec<u32> = self.slid.iter().map(|d| d.to_bits()).collect();
        out.u32s(&bits);
    }

    /// Reads back what [`Sliding::save_state`] wrote, for at most `points` points.
    pub fn load_state(
        &mut self,
        input: &mut StateReader<'_>,
        points: usize,
    ) -> Result<(), CoreError> {
        let mut bits = Vec::new();
        input.u32s_upto("sliding points", points, &mut bits)?;
        let slid: Vec<f32> = bits.into_iter().map(f32::from_bits).collect();
        if !slid.iter().all(|d| d.is_finite() && *d >= 0.0) {
            return Err(CoreError::BadState {
                what: "sliding points".into(),
                why: "a distance slid that is negative or not finite".into(),
            });
        }
        self.moving.clear();
        self.moving
            .extend((0..slid.len() as u32).filter(|&i| slid[i as usize] > 0.0));
        self.now.clear();
        self.now.resize(slid.len(), f32::NAN);
        self.slid = slid;
        Ok(())
    }

    /// Sizes the record to `n` points (new points are not sliding).
    pub fn resize(&mut self, n: usize) {
        self.slid.resize(n, 0.0);
        self.now.resize(n, f32::NAN);
        self.moving.retain(|&i| (i as usize) < n);
    }

    /// Whether point `i` is sliding: it has slid [`SLIP_LENGTH`] past its static cone
    /// without gripping again.
    #[inline]
    pub fn get(&self, i: usize) -> bool {
        self.slid[i] > SLIP_LENGTH
    }

    /// Records the substep just solved: a point some contact of which slid has slid that
    /// much further; any other point grips, and starts again from nothing.
    pub fn update<'t>(&mut self, touches: impl IntoIterator<Item = &'t Touch>) {
        self.next.clear();
        for t in touches.into_iter().filter(|t| t.slid) {
            let i = t.point as usize;
            if self.now[i].is_nan() {
                self.now[i] = 0.0;
                self.next.push(t.point);
            }
            self.now[i] += t.slip;
        }
        for &i in &self.moving {
            if self.now[i as usize].is_nan() {
                self.slid[i as usize] = 0.0; // gripped again
            }
        }
        for &i in &self.next {
            let i = i as usize;
            self.slid[i] += self.now[i];
            self.now[i] = f32::NAN;
        }
        std::mem::swap(&mut self.moving, &mut self.next);
    }
}

/// The contacts of the current step, sorted by point then collider, one per pair.
///
/// Each substep's contacts arrive in point order (the candidate pairs are made point by
/// point), so merging them into the step's list is linear: no sort, and no allocation
/// once the buffers have grown to the scene's number of contacts. The contacts of sleeping
/// points are kept in a list of their own, as they were when the points fell asleep, which
/// the steps leave alone: a query goes through both lists.
#[derive(Debug, Clone, Default)]
pub(crate) struct ContactLog {
    contacts: Vec<Contact>,
    fresh: Vec<Contact>,
    merged: Vec<Contact>,
    /// The sleeping points' contacts.
    asleep: Vec<Contact>,
}

impl ContactLog {
    /// Writes the contacts of the last step (the sleeping points' among them), for a
    /// snapshot and its queries.
    pub fn save_state(&self, out: &mut StateWriter) {
        let words: Vec<u32> = self
            .all()
            .flat_map(|c| {
                [
                    c.point,
                    c.collider,
                    c.normal.x.to_bits(),
                    c.normal.y.to_bits(),
                    c.depth.to_bits(),
                    c.force.to_bits(),
                ]
            })
            .collect();
        out.u32s(&words);
    }

    /// Reads back what [`ContactLog::save_state`] wrote: contacts of points below `points`
    /// with colliders below `colliders`, sorted. They are all the awake points' until the
    /// world says which sleep ([`ContactLog::set_sleeping`]).
    pub fn load_state(
        &mut self,
        input: &mut StateReader<'_>,
        points: usize,
        colliders: usize,
    ) -> Result<(), CoreError> {
        let mut words = Vec::new();
        // A point touches each collider at most once a step.
        let most = 6usize
            .saturating_mul(points)
            .saturating_mul(colliders.max(1));
        input.u32s_upto("contacts", most, &mut words)?;
        let f = f32::from_bits;
        let contacts: Vec<Contact> = words
            .chunks_exact(6)
            .map(|w| Contact {
                point: w[0],
                collider: w[1],
                normal: Vec2::new(f(w[2]), f(w[3])),
                depth: f(w[4]),
                force: f(w[5]),
            })
            .collect();
        let sound = words.len() % 6 == 0
            && contacts.windows(2).all(|w| key(&w[0]) < key(&w[1]))
            && contacts.iter().all(|c| {
                (c.point as usize) < points
                    && (c.collider as usize) < colliders
                    && [c.normal.x, c.normal.y, c.depth, c.force]
                        .iter()
                        .all(|v| v.is_finite())
            });
        if !sound {
            return Err(CoreError::BadState {
                what: "contacts".into(),
                why: "not contacts of this world's points and colliders, in order".into(),
            });
        }
        self.contacts = contacts;
        self.asleep.clear();
        Ok(())
    }

    /// The points `asleep` names now sleep: their contacts of the last step are kept, and
    /// those of points awake again go (the next step finds them again).
    pub fn set_sleeping(&mut self, asleep: &SleepMask) {
        merge(&mut self.contacts, &self.asleep, &mut self.merged);
        self.asleep.clear();
        let kept = self
            .contacts
            .iter()
            .filter(|c| asleep.point(c.point as usize));
        self.asleep.extend(kept);
        self.contacts.retain(|c| !asleep.point(c.point as usize));
    }

    /// Starts a substep; the first substep of a step forgets the previous step.
    pub fn begin_substep(&mut self, substep: u32) {
        if substep == 0 {
            self.contacts.clear();
        }
    }

    /// Ends a substep of `h` s of a step of `frame_dt` s: logs the pairs that touched, each
    /// under the collider `collider` maps its target to, keeping for each point and
    /// collider the deepest entry and the sum of the forces.
    pub fn end_substep<'t>(
        &mut self,
        touches: impl IntoIterator<Item = &'t Touch>,
        collider: impl Fn(u32) -> u32,
        h: f32,
        frame_dt: f32,
    ) {
        self.fresh.clear();
        for t in touches.into_iter().filter(|t| t.touched()) {
            let c = Contact {
                point: t.point,
                collider: collider(t.target),
                normal: t.normal,
                depth: t.depth,
                force: t.impulse(h) / frame_dt,
            };
            // Insert into the current point's run (a handful of entries), in collider order.
            let mut k = self.fresh.len();
            while k > 0 && key(&self.fresh[k - 1]) > key(&c) {
                k -= 1;
            }
            if k > 0 && key(&self.fresh[k - 1]) == key(&c) {
                deepest(&mut self.fresh[k - 1], c);
            } else {
                self.fresh.insert(k, c);
            }
        }
        merge(&mut self.contacts, &self.fresh, &mut self.merged);
    }

    /// Every contact of the last step, the sleeping points' included, by point then
    /// collider.
    pub fn all(&self) -> Contacts<'_> {
        Contacts {
            awake: &self.contacts,
            asleep: &self.asleep,
        }
    }

    /// The contacts of the last step with collider (or plane) `collider`, by point.
    pub fn with(&self, collider: u32) -> impl Iterator<Item = &Contact> + '_ {
        self.all().filter(move |c| c.collider == collider)
    }

    /// The contacts of the last step of point `point`, by collider.
    pub fn of(&self, point: u32) -> &[Contact] {
        let of = |list: &[Contact]| {
            let lo = list.partition_point(|c| c.point < point);
            let hi = list.partition_point(|c| c.point <= point);
            lo..hi
        };
        // A point is awake or asleep: its contacts are all in one list.
        let r = of(&self.contacts);
        if r.is_empty() {
            &self.asleep[of(&self.asleep)]
        } else {
            &self.contacts[r]
        }
    }
}

/// The contacts of a step, awake and sleeping points' merged, by point then collider: what
/// [`Planes::contacts`](crate::Planes::contacts) and
/// [`Colliders::contacts`](crate::Colliders::contacts) return.
#[derive(Debug, Clone)]
pub struct Contacts<'a> {
    awake: &'a [Contact],
    asleep: &'a [Contact],
}

impl<'a> Iterator for Contacts<'a> {
    type Item = &'a Contact;

    fn next(&mut self) -> Option<&'a Contact> {
        let take_awake = match (self.awake.first(), self.asleep.first()) {
            (Some(a), Some(s)) => key(a) < key(s),
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => return None,
        };
        let list = if take_awake {
            &mut self.awake
        } else {
            &mut self.asleep
        };
        let (first, rest) = list.split_first()?;
        *list = rest;
        Some(first)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.awake.len() + self.asleep.len();
        (n, Some(n))
    }
}

impl ExactSizeIterator for Contacts<'_> {}

/// Merges the sorted `new` into the sorted `into`, keeping the deepest entry of a pair in
/// both; `scratch` is the buffer the merge goes through.
fn merge(into: &mut Vec<Contact>, new: &[Contact], scratch: &mut Vec<Contact>) {
    scratch.clear();
    let old = &*into;
    let (mut i, mut j) = (0, 0);
    while i < old.len() || j < new.len() {
        let next = if j == new.len() || (i < old.len() && key(&old[i]) < key(&new[j])) {
            i += 1;
            old[i - 1]
        } else if i == old.len() || key(&new[j]) < key(&old[i]) {
            j += 1;
            new[j - 1]
        } else {
            let mut c = old[i];
            deepest(&mut c, new[j]);
            i += 1;
            j += 1;
            c
        };
        scratch.push(next);
    }
    std::mem::swap(into, scratch);
}

fn key(c: &Contact) -> (u32, u32) {
    (c.point, c.collider)
}

/// Keeps in `into` the deeper of two entries of one pair, with the sum of their forces.
fn deepest(into: &mut Contact, other: Contact) {
    let force = into.force + other.force;
    if other.depth > into.depth {
        *into = other;
    }
    into.force = force;
}

#[cfg(test)]
mod tests {
    use super::*;
    use verlet_core::island::Sleeping;
    use verlet_core::math::vec2;

    #[test]
    fn friction_holds_below_the_static_cone_and_slides_above_it() {
        let n = vec2(0.0, 1.0);
        let m = Material::default().with_friction(0.5, 0.25).unwrap();
        let fresh = || Touch::new(0, 0, 1.0, true);
        // Tangential slip 0.4 against depth 1: inside the static cone (0.5): all removed.
        let c = fresh().correction(n, 1.0, vec2(0.4, -1.0), &m);
        assert!((c - vec2(-0.4, 1.0)).norm() < 1e-6, "{c:?}");
        // Slip 0.6 is outside: kinetic friction removes mu_k * depth = 0.25 of it.
        let c = fresh().correction(n, 1.0, vec2(0.6, -1.0), &m);
        assert!((c - vec2(-0.25, 1.0)).norm() < 1e-6, "{c:?}");
        // A point that was holding breaks away at the static bound, 0.5, and is sliding.
        let mut t = Touch::new(0, 0, 1.0, false);
        let c = t.correction(n, 1.0, vec2(0.6, -1.0), &m);
        assert!((c - vec2(-0.5, 1.0)).norm() < 1e-6, "{c:?}");
        assert!(t.slid);
        // Frictionless: only the push.
        let c = fresh().correction(n, 1.0, vec2(5.0, -1.0), &Material::default());
        assert_eq!(c, n);
    }

    #[test]
    fn the_friction_bound_holds_for_the_substep_not_the_iteration() {
        let n = vec2(0.0, 1.0);
        let m = Material::default().with_friction(0.5, 0.25).unwrap();
        let mut t = Touch::new(0, 0, 1.0, true);
        // Iteration 0: pushed in by 1, no slip. Iteration 1: a constraint drags the point
        // 0.3 sideways and 0.01 in; 0.3 is far above 0.5 * 0.01 but inside 0.5 * 1.01.
        t.correction(n, 1.0, vec2(0.0, -1.0), &m);
        let c = t.correction(n, 0.01, vec2(0.3, -0.01), &m);
        assert!((c - vec2(-0.3, 0.01)).norm() < 1e-6, "{c:?}");
        // A further drag of 0.3: 0.6 in total exceeds 0.505: it slides, the total
        // tangential correction clamped to mu_k * 1.01.
        let c = t.correction(n, 0.0, vec2(0.3, 0.0), &m);
        assert!((c.x - (0.3 - 0.2525)).abs() < 1e-6, "{c:?}");
    }

    #[test]
    fn the_log_keeps_the_deepest_entry_of_each_pair() {
        let mut log = ContactLog::default();
        let mut a = Touch::new(3, 1, 1.0, false);
        a.record(vec2(0.0, 1.0), 0.01, -1.0, 1.0);
        let mut b = Touch::new(2, 1, 1.0, false);
        b.record(vec2(0.0, 1.0), 0.02, -1.0, 1.0);
        let mut c = Touch::new(3, 0, 1.0, false);
        c.record(vec2(0.0, 1.0), 0.05, -1.0, 1.0);
        log.begin_substep(0);
        log.end_substep(&[b, a], |t| t, 1.0, 1.0);
        a.record(vec2(1.0, 0.0), 0.03, -1.0, 1.0);
        log.end_substep(&[Touch::new(1, 0, 1.0, false), a, c], |t| t, 1.0, 1.0);
        let all: Vec<Contact> = log.all().copied().collect();
        let keys: Vec<_> = all.iter().map(|c| (c.point, c.collider)).collect();
        assert_eq!(keys, [(2, 1), (3, 0), (3, 1)], "{all:?}");
        assert_eq!(all[2].depth, 0.03);
        assert_eq!(log.with(1).count(), 2);
        assert_eq!(log.of(3).len(), 2);
        assert!(log.of(1).is_empty());
        // Point 3 sleeps: its contacts stay, as they were, through later steps.
        let flags = [false, false, false, true];
        let mut asleep = SleepMask::default();
        asleep.set(&Sleeping::new(&flags));
        log.set_sleeping(&asleep);
        let (mut d, mut e) = (Touch::new(4, 0, 1.0, false), Touch::new(2, 1, 1.0, false));
        d.record(vec2(0.0, 1.0), 0.04, -1.0, 1.0);
        e.record(vec2(0.0, 1.0), 0.01, -1.0, 1.0);
        log.begin_substep(0);
        log.end_substep(&[e, d], |t| t, 1.0, 1.0);
        let keys = |log: &ContactLog| log.all().map(|c| (c.point, c.collider)).collect::<Vec<_>>();
        assert_eq!(keys(&log), [(2, 1), (3, 0), (3, 1), (4, 0)]);
        assert_eq!(log.all().len(), 4);
        assert_eq!(
            (log.of(3).len(), log.of(3)[1].depth, log.of(4).len()),
            (2, 0.03, 1)
        );
        assert_eq!(log.with(1).count(), 2);
        // Awake again, it has no contacts until the next step finds them.
        log.set_sleeping(&SleepMask::default());
        assert_eq!(keys(&log), [(2, 1), (3, 0), (3, 1), (4, 0)]);
        log.begin_substep(0);
        log.end_substep(&[], |t| t, 1.0, 1.0);
        assert_eq!(log.all().len(), 0);
    }
}
