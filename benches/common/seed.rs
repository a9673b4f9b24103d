//! The seed design, as a baseline: what the engine replaced, kept so every scene bench can
//! print verlet against it in the same run.
//!
//! A list of point objects (each its own heap allocation, shared by reference), a list of
//! constraint objects behind a trait, and the seed's loop: Verlet with `v *= 0.98`, then 7
//! Gauss-Seidel iterations over every constraint in list order. Written the way the seed
//! wrote it, not tuned.

#![allow(dead_code)]

use std::cell::RefCell;
use std::rc::Rc;

use verlet::Vec2;
use verlet::math::{perp, rotate, signed_angle, vec2};

/// One point object.
pub struct Particle {
    pub position: Vec2,
    pub previous: Vec2,
    pub inv_mass: f32,
    pub radius: f32,
}

pub type ParticleRef = Rc<RefCell<Particle>>;

/// One constraint object.
pub trait Constraint {
    fn solve(&self);
}

pub struct Stick {
    a: ParticleRef,
    b: ParticleRef,
    rest: f32,
}

impl Constraint for Stick {
    fn solve(&self) {
        let mut a = self.a.borrow_mut();
        let mut b = self.b.borrow_mut();
        let delta = b.position - a.position;
        let len = delta.norm();
        let w = a.inv_mass + b.inv_mass;
        if len == 0.0 || w == 0.0 {
            return;
        }
        let diff = (len - self.rest) / (len * w);
        let (wa, wb) = (a.inv_mass, b.inv_mass);
        a.position += delta * (diff * wa);
        b.position -= delta * (diff * wb);
    }
}

pub struct Pressure {
    points: Vec<ParticleRef>,
    target: f32,
}

impl Constraint for Pressure {
    fn solve(&self) {
        let n = self.points.len();
        let pos: Vec<Vec2> = self.points.iter().map(|p| p.borrow().position).collect();
        let mut area = 0.0;
        for i in 0..n {
            let (p, q) = (pos[i], pos[(i + 1) % n]);
            area += p.x * q.y - q.x * p.y;
        }
        area *= 0.5;
        let mut denom = 0.0;
        let mut grads = Vec::with_capacity(n);
        for i in 0..n {
            let g = -perp(pos[(i + 1) % n] - pos[(i + n - 1) % n]) * 0.5;
            denom += self.points[i].borrow().inv_mass * g.norm_squared();
            grads.push(g);
        }
        if denom == 0.0 {
            return;
        }
        let s = (self.target - area) / denom;
        for (p, g) in self.points.iter().zip(grads) {
            let mut p = p.borrow_mut();
            let w = p.inv_mass;
            p.position += g * (s * w);
        }
    }
}

pub struct Reach {
    chain: Vec<ParticleRef>,
    pub target: Vec2,
}

impl Constraint for Reach {
    fn solve(&self) {
        let n = self.chain.len();
        for j in (0..n - 1).rev() {
            let pivot = self.chain[j].borrow().position;
            let tip = self.chain[n - 1].borrow().position;
            let angle = signed_angle(tip - pivot, self.target - pivot);
            let (c, s) = (angle.cos(), angle.sin());
            for p in &self.chain[j + 1..] {
                let mut p = p.borrow_mut();
                if p.inv_mass > 0.0 {
                    p.position = pivot + rotate(p.position - pivot, c, s);
                }
            }
        }
    }
}

pub struct Floor {
    particles: Vec<ParticleRef>,
    height: f32,
}

impl Constraint for Floor {
    fn solve(&self) {
        for p in &self.particles {
            let mut p = p.borrow_mut();
            let floor = self.height + p.radius;
            if p.position.y < floor && p.inv_mass > 0.0 {
                p.position.y = floor;
            }
        }
    }
}

/// The seed's world.
#[derive(Default)]
pub struct SeedWorld {
    pub particles: Vec<ParticleRef>,
    pub constraints: Vec<Box<dyn Constraint>>,
}

pub const ITERATIONS: usize = 7;

impl SeedWorld {
    pub fn particle(&mut self, position: Vec2, inv_mass: f32, radius: f32) -> ParticleRef {
        let p = Rc::new(RefCell::new(Particle {
            position,
            previous: position,
            inv_mass,
            radius,
        }));
        self.particles.push(p.clone());
        p
    }

    pub fn stick(&mut self, a: &ParticleRef, b: &ParticleRef) {
        let rest = (b.borrow().position - a.borrow().position).norm();
        self.constraints.push(Box::new(Stick {
            a: a.clone(),
            b: b.clone(),
            rest,
        }));
    }

    pub fn step(&mut self, dt: f32) {
        let g = vec2(0.0, -9.81) * (dt * dt);
        for p in &self.particles {
            let mut p = p.borrow_mut();
            if p.inv_mass == 0.0 {
                continue;
            }
            let v = (p.position - p.previous) * 0.98;
            p.previous = p.position;
            p.position += v + g;
        }
        for _ in 0..ITERATIONS {
            for c in &self.constraints {
                c.solve();
            }
        }
    }

    /// Distance constraints solved per step.
    pub fn projections(&self) -> usize {
        self.constraints.len() * ITERATIONS
    }
}

/// A rope of `segments` links from `start` to `end`, pinned at `start`, 0.1 kg points.
pub fn rope(w: &mut SeedWorld, start: Vec2, end: Vec2, segments: usize) -> Vec<ParticleRef> {
    let pts: Vec<ParticleRef> = (0..=segments)
        .map(|k| {
            let p = start + (end - start) * (k as f32 / segments as f32);
            w.particle(p, if k == 0 { 0.0 } else { 10.0 }, 0.0)
        })
        .collect();
    for pair in pts.windows(2) {
        w.stick(&pair[0], &pair[1]);
    }
    pts
}

/// A cloth of `n` x `n` points 0.05 m apart, 0.01 kg each, its top row pinned, links row
/// by row as `verlet::scene::cloth` adds them.
pub fn cloth(w: &mut SeedWorld, n: usize) {
    let pts: Vec<ParticleRef> = (0..n * n)
        .map(|k| {
            let (r, c) = (k / n, k % n);
            w.particle(
                vec2(c as f32, -(r as f32)) * 0.05,
                if r == 0 { 0.0 } else { 100.0 },
                0.0,
            )
        })
        .collect();
    for r in 0..n {
        for c in 0..n - 1 {
            w.stick(&pts[r * n + c], &pts[r * n + c + 1]);
        }
        if r + 1 < n {
            for c in 0..n {
                w.stick(&pts[r * n + c], &pts[(r + 1) * n + c]);
            }
        }
    }
}

/// A ring of `n` points of 0.05 kg on radius `radius` around `centre`, perimeter sticks and
/// a pressure constraint, with a floor at 0 it collides with.
pub fn blob(w: &mut SeedWorld, centre: Vec2, radius: f32, n: usize) {
    let pts: Vec<ParticleRef> = (0..n)
        .map(|k| {
            let a = std::f32::consts::TAU * k as f32 / n as f32;
            w.particle(centre + vec2(a.cos(), a.sin()) * radius, 20.0, 0.0)
        })
        .collect();
    for k in 0..n {
        w.stick(&pts[k], &pts[(k + 1) % n]);
    }
    let target = 0.5 * n as f32 * radius * radius * (std::f32::consts::TAU / n as f32).sin();
    w.constraints.push(Box::new(Pressure {
        points: pts.clone(),
        target,
    }));
    w.constraints.push(Box::new(Floor {
        particles: pts,
        height: 0.0,
    }));
}

/// An arm of `segments` links of `length` m from a pinned root, reaching for `target`.
pub fn arm(w: &mut SeedWorld, root: Vec2, segments: usize, length: f32, target: Vec2) {
    let end = root + vec2(segments as f32 * length, 0.0);
    let chain = rope(w, root, end, segments);
    w.constraints.push(Box::new(Reach { chain, target }));
}

/// A chain of `segments` links of `length` m hung straight down from a pin, 1 kg points,
/// the last point of mass `end_mass` kg.
pub fn heavy_chain(w: &mut SeedWorld, segments: usize, length: f32, end_mass: f32) {
    let pts: Vec<ParticleRef> = (0..=segments)
        .map(|k| {
            let inv_mass = match k {
                0 => 0.0,
                k if k == segments => 1.0 / end_mass,
                _ => 1.0,
            };
            w.particle(vec2(0.0, -(k as f32) * length), inv_mass, 0.0)
        })
        .collect();
    for pair in pts.windows(2) {
        w.stick(&pair[0], &pair[1]);
    }
}
