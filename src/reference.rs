//! Reference problems with known answers, and the analytic solutions they are measured
//! against.
//!
//! Each problem builds its scene from [`crate::scene`], steps it under given [`Settings`],
//! and returns what it measured: its errors against the exact (or converged) answer and the
//! wall time spent in [`World::step`](crate::World::step). The tests assert on the errors; the accuracy bench
//! (`cargo bench --bench accuracy`) sweeps the settings and charts error against run time.

use std::f64::consts::PI;

/// The complete elliptic integral of the first kind `K(k)`, with modulus `k` in [0, 1),
/// by the arithmetic-geometric mean: `K(k) = pi / (2 AGM(1, sqrt(1 - k^2)))`.
pub fn elliptic_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0f64, (1.0 - k * k).sqrt());
    for _ in 0..64 {
        if (a - b).abs() <= 1e-15 * a {
            break;
        }
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    PI / (2.0 * a)
}

/// The exact period (s) of a simple pendulum of length `length` (m) under gravity `g`
/// (m/s^2) released from rest at `amplitude` radians from the bottom:
/// `4 sqrt(L / g) K(sin(amplitude / 2))`.
pub fn pendulum_period(length: f64, g: f64, amplitude: f64) -> f64 {
    4.0 * (length / g).sqrt() * elliptic_k((0.5 * amplitude).sin())
}

/// Position (m) at time `t` (s) of a point thrown from `x0` (m) at `v0` (m/s) under constant
/// acceleration `a` (m/s^2): `x0 + v0 t + a t^2 / 2`.
pub fn free_fall(x0: f64, v0: f64, a: f64, t: f64) -> f64 {
    x0 + v0 * t + 0.5 * a * t * t
}

/// The angular frequency (rad/s) of a mass `m` (kg) on a spring of stiffness `k` (N/m):
/// `sqrt(k / m)`.
pub fn spring_frequency(k: f64, m: f64) -> f64 {
    (k / m).sqrt()
}

/// The tip deflection of a cantilever of length `length` (m) and flexural rigidity `ei`
/// (N m^2) under a uniform load `q` (N/m), by Euler-Bernoulli beam theory:
/// `q L^4 / (8 EI)`, in m.
pub fn cantilever_tip_deflection(q: f64, length: f64, ei: f64) -> f64 {
    q * length.powi(4) / (8.0 * ei)
}

#[cfg(all(feature = "constraints", feature = "collide", feature = "ik"))]
pub use problems::*;

#[cfg(all(feature = "constraints", feature = "collide", feature = "ik"))]
mod problems {
    use std::time::{Duration, Instant};

    use super::*;
    use crate::prelude::*;
    use verlet_constraints::Solver;

    /// How a problem is stepped.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Settings {
        /// Frames per second (the world steps once per frame).
        pub frame_rate: f32,
        /// Substeps per frame.
        pub substeps: u32,
        /// Solver iterations per substep.
        pub iterations: u32,
        /// The projection of every constraint set.
        pub projection: Projection,
        /// The solver of the distance constraints.
        pub solver: Solver,
    }

    impl Settings {
        /// `substeps` x `iterations` at 60 Hz, Gauss-Seidel.
        pub fn new(projection: Projection, substeps: u32, iterations: u32) -> Self {
            Settings {
                frame_rate: 60.0,
                substeps,
                iterations,
                projection,
                solver: Solver::GaussSeidel,
            }
        }

        /// The same settings with `solver`.
        pub fn with_solver(mut self, solver: Solver) -> Self {
            self.solver = solver;
            self
        }

        /// The same settings at `frame_rate` frames per second.
        pub fn at(mut self, frame_rate: f32) -> Self {
            self.frame_rate = frame_rate;
            self
        }

        fn dt(&self) -> f32 {
            1.0 / self.frame_rate
        }

        /// A world with these settings, gravity -9.81 m/s^2, no damping, profiling off, and
        /// one stage per layer.
        fn world(&self) -> (World, Layers) {
            self.world_with(vec2(0.0, -9.81), Damping::NONE)
        }

        fn world_with(&self, gravity: Vec2, damping: Damping) -> (World, Layers) {
            let config = WorldConfig {
                substeps: self.substeps,
                iterations: self.iterations,
                gravity,
                damping,
                ..WorldConfig::default()
            };
            let mut w = World::new(config).expect("valid settings");
            w.set_profiling(false);
            let layers = Layers::add(&mut w, self.projection).expect("empty stages are valid");
            w.edit_stage(layers.links, |d, _| d.set_solver(self.solver))
                .expect("empty set");
            (w, layers)
        }
    }

    /// Steps `world` for `frames` frames of `dt`, calling `each` after every frame, and
    /// returns the time spent stepping (the cost of reading the clock taken out).
    fn run(world: &mut World, dt: f32, frames: usize, mut each: impl FnMut(&World)) -> Duration {
        let mut spent = Duration::ZERO;
        for _ in 0..frames {
            let t = Instant::now();
            world.step(dt).expect("valid dt");
            spent += t.elapsed();
            each(world);
        }
        spent.saturating_sub(clock_cost() * frames as u32)
    }

    /// What one `Instant::now()` and `elapsed()` pair costs on this machine, measured once.
    fn clock_cost() -> Duration {
        static COST: std::sync::OnceLock<Duration> = std::sync::OnceLock::new();
        *COST.get_or_init(|| {
            let n = 10_000u32;
            let mut sum = Duration::ZERO;
            for _ in 0..n {
                let t = Instant::now();
                sum += t.elapsed();
            }
            sum / n
        })
    }

    /// What a problem measured.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Outcome {
        /// The problem's main error, in the unit its docs give.
        pub error: f64,
        /// A second error where the problem has one (the pendulum's energy, the heavy
        /// chain's force), else NaN.
        pub second: f64,
        /// Wall time in `World::step`, per frame.
        pub time_per_frame: Duration,
    }

    fn outcome(error: f64, second: f64, spent: Duration, frames: usize) -> Outcome {
        Outcome {
            error,
            second,
            time_per_frame: spent / frames.max(1) as u32,
        }
    }

    /// A point thrown at (3, 12) m/s from (1, 2) m, stepped 2 s: the largest distance (m)
    /// from `x0 + v0 t + g t^2 / 2` at any frame.
    pub fn free_fall_error(s: &Settings) -> Outcome {
        let (mut w, _) = s.world();
        w.add_point(Point::new(vec2(1.0, 2.0)).with_velocity(vec2(3.0, 12.0)))
            .expect("finite");
        let frames = (2.0 * s.frame_rate) as usize;
        let mut worst = 0.0f64;
        let mut k = 0usize;
        let dt = s.dt() as f64;
        let spent = run(&mut w, s.dt(), frames, |w| {
            k += 1;
            let t = k as f64 * dt;
            let p = w.points().position(0).expect("one point");
            let e = (p.x as f64 - free_fall(1.0, 3.0, 0.0, t))
                .hypot(p.y as f64 - free_fall(2.0, 12.0, -9.81, t));
            worst = worst.max(e);
        });
        outcome(worst, f64::NAN, spent, frames)
    }

    /// The pendulum: a 1 kg bob on a rigid 1 m link from a pinned anchor, released from
    /// rest at `amplitude` radians, undamped, for `seconds`.
    ///
    /// `error`: the relative error of the mean period (from the bob's crossings of the
    /// bottom, interpolated) against [`pendulum_period`]. `second`: the largest relative
    /// error at any frame of the swing energy, kinetic plus potential above the lowest
    /// point, with the velocity by central difference of the frame positions.
    pub fn pendulum(s: &Settings, amplitude: f32, seconds: f32) -> Outcome {
        let (mut w, l) = s.world();
        let anchor = w
            .add_point(Point::new(vec2(0.0, 0.0)).pinned())
            .expect("finite");
        let bob = w
            .add_point(Point::new(vec2(amplitude.sin(), -amplitude.cos())).with_mass(1.0))
            .expect("finite");
        w.edit_stage(l.links, |d, p| d.add(p, anchor, bob, Link::rigid()))
            .expect("valid link");
        let frames = (seconds * s.frame_rate) as usize;
        let dt = s.dt() as f64;
        let g = 9.81f64;
        let e0 = g * (1.0 - (amplitude as f64).cos());
        let mut trail: Vec<[f64; 2]> = Vec::with_capacity(frames + 1);
        trail.push([amplitude.sin() as f64, -(amplitude.cos() as f64)]);
        let spent = run(&mut w, s.dt(), frames, |w| {
            let p = w.points().position(bob).expect("bob");
            trail.push([p.x as f64, p.y as f64]);
        });
        let mut worst = 0.0f64;
        for k in 1..trail.len() - 1 {
            let v = [
                (trail[k + 1][0] - trail[k - 1][0]) / (2.0 * dt),
                (trail[k + 1][1] - trail[k - 1][1]) / (2.0 * dt),
            ];
            let e = 0.5 * (v[0] * v[0] + v[1] * v[1]) + g * (trail[k][1] + 1.0);
            worst = worst.max((e - e0).abs() / e0);
        }
        // Crossings of x = 0 moving in -x, linearly interpolated.
        let mut crossings = Vec::new();
        for k in 1..trail.len() {
            let (a, b) = (trail[k - 1][0], trail[k][0]);
            if a > 0.0 && b <= 0.0 {
                crossings.push((k - 1) as f64 * dt + dt * a / (a - b));
            }
        }
        let period = if crossings.len() >= 2 {
            (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64
        } else {
            f64::INFINITY
        };
        let exact = pendulum_period(1.0, g, amplitude as f64);
        outcome(((period - exact) / exact).abs(), worst, spent, frames)
    }

    /// A 1 kg mass on a spring of stiffness `k` N/m (a link of compliance `1 / k`) from a
    /// pinned anchor, weightless, set moving along the spring at 0.1 m/s from its rest
    /// length, for `seconds`. `error`: the relative error of the measured angular frequency
    /// (from the crossings of the rest length) against [`spring_frequency`].
    pub fn spring(s: &Settings, k: f32, seconds: f32) -> Outcome {
        let (mut w, l) = s.world_with(Vec2::zeros(), Damping::NONE);
        let anchor = w
            .add_point(Point::new(vec2(0.0, 0.0)).pinned())
            .expect("finite");
        let mass = w
            .add_point(Point::new(vec2(1.0, 0.0)).with_velocity(vec2(0.1, 0.0)))
            .expect("finite");
        let link = Link::rigid().with_compliance(1.0 / k);
        w.edit_stage(l.links, |d, p| d.add(p, anchor, mass, link))
            .expect("valid link");
        let frames = (seconds * s.frame_rate) as usize;
        let dt = s.dt() as f64;
        let (mut last, mut frame, mut crossings) = (0.0f64, 0usize, Vec::new());
        let spent = run(&mut w, s.dt(), frames, |w| {
            frame += 1;
            let x = w.points().position(mass).expect("mass").x as f64 - 1.0;
            if last > 0.0 && x <= 0.0 {
                crossings.push((frame - 1) as f64 * dt + dt * last / (last - x));
            }
            last = x;
        });
        let omega = if crossings.len() >= 2 {
            2.0 * PI * (crossings.len() - 1) as f64
                / (crossings[crossings.len() - 1] - crossings[0])
        } else {
            0.0
        };
        let exact = spring_frequency(k as f64, 1.0);
        outcome(((omega - exact) / exact).abs(), f64::NAN, spent, frames)
    }

    /// A cantilever of 20 points 0.05 m apart along +x, 0.01 kg each and half that at the
    /// free end (a uniform beam lumped at its points), clamped by pinning its first two
    /// points, as one rod (`verlet_constraints::Rods`): inextensible, with bends of
    /// compliance 3e-3 rad/(N m) at every joint past the clamp and half that at the
    /// clamp, whose joint stands for half a segment of beam. That is the discrete
    /// Euler-Bernoulli beam of `EI = 0.05 / 3e-3` N m^2, whose tip deflection under its
    /// weight converges to the continuous beam's: at 20 points the two differ by 0.3 %.
    /// Released straight, damped at 4/s, for `seconds`. With `Solver::Direct` the beam is
    /// one rod (`verlet_constraints::Rods`), its links and bends solved together; with any
    /// other solver its links are distance constraints on that solver and its bends a
    /// `BendConstraints` set after them, each solved on its own.
    ///
    /// `error`: the relative error of the tip's sag at the end against
    /// [`cantilever_tip_deflection`] (PBD has no compliance, so its beam is rigid and its
    /// error is about 1).
    pub fn cantilever(s: &Settings, seconds: f32) -> Outcome {
        use verlet_constraints::{Bend, BendConstraints, Rods};
        let (n, spacing, mass, alpha) = (20usize, 0.05f32, 0.01f32, 3e-3f32);
        let damping = Damping::from_rate(4.0).expect("a rate");
        let (mut w, l) = s.world_with(vec2(0.0, -9.81), damping);
        let pts: Vec<Point> = (0..n)
            .map(|k| {
                let m = if k == n - 1 { mass / 2.0 } else { mass };
                let p = Point::new(vec2(spacing * k as f32, 0.0)).with_mass(m);
                if k < 2 { p.pinned() } else { p }
            })
            .collect();
        let points = w.add_points(&pts).expect("finite points");
        let (first, bend) = (points.start, Bend::rigid().with_compliance(alpha));
        if s.solver == Solver::Direct {
            let rods = w.add_stage(Rods::new(s.projection)).expect("a stage");
            let chain = points.clone();
            let rod = w
                .edit_stage(rods, |r, p| r.add(p, chain, Link::rigid(), bend))
                .expect("a rod");
            w.edit_stage(rods, |r, _| r.set_bend_compliance(rod, 0, alpha / 2.0))
                .expect("a joint");
        } else {
            let bends = w
                .add_stage(BendConstraints::new(s.projection))
                .expect("a stage");
            w.edit_stage(l.links, |d, p| {
                d.add_all(
                    p,
                    (first..points.end - 1).map(|k| (k, k + 1, Link::rigid())),
                )
            })
            .expect("links");
            w.edit_stage(bends, |b, p| {
                for j in 1..n - 1 {
                    let joint = if j == 1 { alpha / 2.0 } else { alpha };
                    let at = first + j;
                    b.add(p, at - 1, at, at + 1, bend.with_compliance(joint))?;
                }
                Ok::<_, WorldError>(())
            })
            .expect("bends");
        }
        let frames = (seconds * s.frame_rate) as usize;
        let spent = run(&mut w, s.dt(), frames, |_| {});
        let sag = -w.points().position(points.end - 1).expect("the tip").y as f64;
        let length = (spacing * (n - 2) as f32) as f64;
        let q = (mass * 9.81 / spacing) as f64;
        let exact = cantilever_tip_deflection(q, length, (spacing / alpha) as f64);
        outcome((sag / exact - 1.0).abs(), f64::NAN, spent, frames)
    }

    /// The heavy chain of "Small Steps" (Macklin et al. 2019): 20 particles of 1 kg, the top
    /// one pinned, links of 0.01 m, and an end mass `ratio` times heavier, hanging straight
    /// at rest at t = 0, undamped, for `seconds`.
    ///
    /// `error`: the largest relative stretch of the whole chain at any frame. `second`: the
    /// relative error of the top link's force, averaged over the last half second, against
    /// its exact static value, the weight of everything below it.
    pub fn heavy_chain(s: &Settings, ratio: f32, seconds: f32) -> Outcome {
        let (mut w, l) = s.world();
        let spec = RopeSpec {
            point_mass: 1.0,
            end_mass: Some(ratio),
            ..RopeSpec::new(vec2(0.0, 0.0), vec2(0.0, -0.2), 20)
        };
        let chain = scene::rope(&mut w, l.links, &spec).expect("valid chain");
        w.edit_stage(l.links, |d, _| {
            d.set_forces(true);
            Ok::<_, WorldError>(())
        })
        .expect("links");
        let frames = (seconds * s.frame_rate) as usize;
        let tail = ((0.5 * s.frame_rate) as usize).clamp(1, frames);
        let (mut worst, mut frame, mut force_sum) = (0.0f64, 0usize, 0.0f64);
        let top = chain.links.start;
        let spent = run(&mut w, s.dt(), frames, |w| {
            frame += 1;
            let d = w.stage(l.links).expect("links");
            let length: f64 = chain
                .links
                .clone()
                .map(|k| d.length(w.points(), k).expect("link") as f64)
                .sum();
            worst = worst.max((length / 0.2 - 1.0).abs());
            if frame > frames - tail {
                force_sum += d.force(top).expect("top link") as f64;
            }
        });
        let exact = (19.0 + ratio as f64) * 9.81;
        let force = force_sum / tail as f64;
        outcome(worst, ((force - exact) / exact).abs(), spent, frames)
    }

    /// How the curtain starts.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum CurtainStart {
        /// Hanging straight down at its rest lengths.
        Hanging,
        /// Sheared 20 degrees, every link at rest, released to swing: point (i, j) at
        /// (0.02 i + 0.02 j sin 20°, -0.02 j cos 20°).
        Sheared,
    }

    /// The curtain of docs/ACCURACY.md: `columns` x `rows` points (128 x 128 there) 0.02 m
    /// apart, 0.01 kg each, the whole top row pinned, structural links only (none between
    /// two pinned points), added to `links` point by point, row by row: the link to the
    /// right, then the link down. Returns the links' indices.
    pub fn curtain(
        world: &mut World,
        links: StageHandle<DistanceConstraints>,
        (columns, rows): (usize, usize),
        start: CurtainStart,
    ) -> Result<std::ops::Range<usize>, WorldError> {
        let spacing = 0.02f32;
        let tilt = match start {
            CurtainStart::Hanging => 0.0,
            CurtainStart::Sheared => 20f32.to_radians(),
        };
        let pts: Vec<Point> = (0..columns * rows)
            .map(|k| {
                let (i, j) = ((k % columns) as f32, (k / columns) as f32);
                let at = vec2(i + j * tilt.sin(), -j * tilt.cos()) * spacing;
                let p = Point::new(at);
                if k < columns {
                    p.pinned()
                } else {
                    p.with_mass(0.01)
                }
            })
            .collect();
        let first = world.add_points(&pts)?.start;
        let id = |i: usize, j: usize| first + j * columns + i;
        let mut pairs = Vec::with_capacity(2 * columns * rows);
        for j in 0..rows {
            for i in 0..columns {
                if i + 1 < columns && j > 0 {
                    pairs.push((id(i, j), id(i + 1, j), Link::rigid()));
                }
                if j + 1 < rows {
                    pairs.push((id(i, j), id(i, j + 1), Link::rigid()));
                }
            }
        }
        world.edit_stage(links, |d, p| d.add_all(p, pairs))
    }

    /// The worst strain `|length - rest| / rest` over every link of `links`: infinite if
    /// a length is not finite.
    pub fn max_strain(world: &World, links: StageHandle<DistanceConstraints>) -> f32 {
        match world.stage(links) {
            Ok(d) => link_strain(d, world.points()),
            Err(_) => f32::NAN,
        }
    }

    /// [`max_strain`] of a set of links over any point storage, for a set stepped by hand.
    pub fn link_strain<S: crate::PointStorage + ?Sized>(
        links: &DistanceConstraints,
        points: &S,
    ) -> f32 {
        (0..links.len())
            .map(|k| {
                let rest = links.rest_length(k).unwrap_or(1.0).max(f32::MIN_POSITIVE);
                (links.length(points, k).unwrap_or(f32::INFINITY) - rest).abs() / rest
            })
            .fold(0.0, |worst, s| {
                if s.is_finite() {
                    worst.max(s)
                } else {
                    f32::INFINITY
                }
            })
    }

    /// The curtain ([`curtain`], `n` x `n`) under `s` for `seconds`, with tethers
    /// ([`scene::tethers`]) if `tethers`: `error` is the worst strain after the last frame
    /// when it starts hanging, the worst after any frame when it starts sheared; `second`
    /// counts the points the world repaired.
    pub fn curtain_strain(
        s: &Settings,
        n: usize,
        start: CurtainStart,
        tethers: bool,
        seconds: f32,
    ) -> Outcome {
        curtain_strain_with(s, n, start, seconds, |w, links| {
            if tethers {
                scene::tethers(w, links).expect("valid tethers");
            }
        })
    }

    /// [`curtain_strain`] with `extra` adding stages of its own to the world once the
    /// curtain is built (a candidate solver, say), given the curtain's links.
    pub fn curtain_strain_with(
        s: &Settings,
        n: usize,
        start: CurtainStart,
        seconds: f32,
        extra: impl FnOnce(&mut World, StageHandle<DistanceConstraints>),
    ) -> Outcome {
        let (mut w, l) = s.world();
        curtain(&mut w, l.links, (n, n), start).expect("valid curtain");
        extra(&mut w, l.links);
        let frames = (seconds * s.frame_rate) as usize;
        let (mut worst, mut repaired) = (0.0f32, 0usize);
        let spent = run(&mut w, s.dt(), frames, |w| {
            repaired += w.stats().repaired_points;
            if start == CurtainStart::Sheared {
                worst = worst.max(max_strain(w, l.links));
            }
        });
        if start == CurtainStart::Hanging {
            worst = max_strain(&w, l.links);
        }
        outcome(worst as f64, repaired as f64, spent, frames)
    }

    /// A compliant rope hung at rest (10 links of 0.1 m, 0.1 kg per point, each link of
    /// compliance `compliance` m/N), settled for 3 s with damping: returns its total stretch
    /// in m. The exact static stretch is `compliance m g n (n + 1) / 2` = 0.539 * compliance
    /// (the link `j` from the bottom carries `j` points).
    pub fn compliant_rope_stretch(s: &Settings, compliance: f32) -> f64 {
        let (mut w, l) = s.world_with(vec2(0.0, -9.81), Damping::from_rate(4.0).expect("valid"));
        let spec = RopeSpec {
            link: Link::rigid().with_compliance(compliance),
            ..RopeSpec::new(vec2(0.0, 0.0), vec2(0.0, -1.0), 10)
        };
        let rope = scene::rope(&mut w, l.links, &spec).expect("valid rope");
        run(&mut w, s.dt(), (3.0 * s.frame_rate) as usize, |_| {});
        let d = w.stage(l.links).expect("links");
        rope.links
            .map(|k| d.length(w.points(), k).expect("link") as f64)
            .sum::<f64>()
            - 1.0
    }

    /// How a reference rope starts.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum RopeStart {
        /// Hanging straight down at rest.
        Hanging,
        /// Held out horizontally at rest, then let go: it swings.
        Horizontal,
    }

    /// Positions of every point of a rope, relative to its anchor, at a series of frames.
    #[derive(Debug, Clone, PartialEq)]
    pub struct Trajectory {
        /// One entry per recorded frame, one position (m) per point.
        pub frames: Vec<Vec<[f64; 2]>>,
    }

    impl Trajectory {
        /// The root-mean-square distance (m) between matching points of two trajectories,
        /// over every recorded frame.
        pub fn rms_distance(&self, other: &Trajectory) -> f64 {
            let (mut sum, mut n) = (0.0, 0usize);
            for (a, b) in self.frames.iter().zip(&other.frames) {
                for (p, q) in a.iter().zip(b) {
                    sum += (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
                    n += 1;
                }
            }
            (sum / n.max(1) as f64).sqrt()
        }

        /// The largest distance (m) between matching points at any recorded frame.
        pub fn max_distance(&self, other: &Trajectory) -> f64 {
            self.frames
                .iter()
                .zip(&other.frames)
                .flat_map(|(a, b)| a.iter().zip(b))
                .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
                .fold(0.0, f64::max)
        }
    }

    /// The reference rope: 16 links of 0.125 m (2 m), 0.1 kg per point, pinned at `origin`,
    /// undamped, stepped for `seconds` and recorded every `every` frames. The link length is
    /// a power of two so the rope's geometry is exact at any origin.
    pub fn rope_trajectory(
        s: &Settings,
        start: RopeStart,
        origin: Vec2,
        seconds: f32,
        every: usize,
    ) -> (Trajectory, Duration) {
        let (mut w, l) = s.world();
        let end = match start {
            RopeStart::Hanging => origin + vec2(0.0, -2.0),
            RopeStart::Horizontal => origin + vec2(2.0, 0.0),
        };
        let rope = scene::rope(&mut w, l.links, &RopeSpec::new(origin, end, 16)).expect("valid");
        let frames = (seconds * s.frame_rate) as usize;
        let mut out = Trajectory { frames: Vec::new() };
        let mut frame = 0usize;
        let spent = run(&mut w, s.dt(), frames, |w| {
            frame += 1;
            if frame.is_multiple_of(every.max(1)) {
                let at = |i| {
                    let p = w.points().position(i).expect("rope point");
                    [(p.x - origin.x) as f64, (p.y - origin.y) as f64]
                };
                out.frames.push(rope.points.clone().map(at).collect());
            }
        });
        (out, spent / frames.max(1) as u32)
    }

    /// The reference rope run converged, recorded like [`rope_trajectory`] every 15 frames
    /// at 60 Hz: the same model (position Verlet, rigid links) integrated in `f64` with
    /// `substeps` substeps per frame, every link held to 1e-13 m each substep by SHAKE with
    /// Newton steps on the chain's tridiagonal system.
    ///
    /// An `f32` run cannot serve: its constraint evaluations carry rounding noise of about
    /// 1e-8 m, which every substep turns into a velocity error of noise / h, so below a
    /// certain h smaller steps make it worse, not better. In `f64`, 2048 substeps agree with
    /// 4096 to 5e-8 m RMS over a second of swinging (`tests/accuracy.rs` checks it).
    pub fn converged_rope(start: RopeStart, seconds: f32, substeps: u32) -> Trajectory {
        let n = 16usize;
        let (len, w, g) = (0.125f64, 10.0f64, -9.81f64);
        let mut x: Vec<[f64; 2]> = (0..=n)
            .map(|k| match start {
                RopeStart::Hanging => [0.0, -(k as f64) * len],
                RopeStart::Horizontal => [k as f64 * len, 0.0],
            })
            .collect();
        let inv_mass = |k: usize| if k == 0 { 0.0 } else { w };
        let h = 1.0 / (60.0 * substeps as f64);
        // Started from rest, the first step falls g h^2 / 2, not g h^2: the previous position
        // sits where a point at rest at t = 0 would have been at t = -h.
        let mut prev: Vec<[f64; 2]> = x
            .iter()
            .enumerate()
            .map(|(k, p)| [p[0], p[1] + 0.5 * g * h * h * inv_mass(k).signum()])
            .collect();
        let frames = (seconds * 60.0) as usize;
        let (mut lower, mut diag, mut upper, mut rhs) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut out = Trajectory { frames: Vec::new() };
        for frame in 1..=frames {
            for _ in 0..substeps {
                let start_pos = x.clone();
                for k in 1..=n {
                    let v = [x[k][0] - prev[k][0], x[k][1] - prev[k][1]];
                    x[k] = [x[k][0] + v[0], x[k][1] + v[1] + g * h * h];
                }
                let dir0: Vec<[f64; 2]> = (0..n)
                    .map(|k| {
                        [
                            start_pos[k + 1][0] - start_pos[k][0],
                            start_pos[k + 1][1] - start_pos[k][1],
                        ]
                    })
                    .collect();
                for _ in 0..50 {
                    // Residuals and the Jacobian (now) times W times the start gradients.
                    let mut worst = 0.0f64;
                    for k in 0..n {
                        let d = [x[k + 1][0] - x[k][0], x[k + 1][1] - x[k][1]];
                        let l = d[0].hypot(d[1]);
                        let c = l - len;
                        worst = worst.max(c.abs());
                        let u = [d[0] / l, d[1] / l];
                        let g0 = dir0[k];
                        diag[k] = (inv_mass(k) + inv_mass(k + 1)) * (u[0] * g0[0] + u[1] * g0[1]);
                        rhs[k] = -c;
                        if k + 1 < n {
                            let g1 = dir0[k + 1];
                            upper[k] = -inv_mass(k + 1) * (u[0] * g1[0] + u[1] * g1[1]);
                        }
                        if k > 0 {
                            let gp = dir0[k - 1];
                            lower[k] = -inv_mass(k) * (u[0] * gp[0] + u[1] * gp[1]);
                        }
                    }
                    if worst < 1e-13 {
                        break;
                    }
                    // Thomas, in f64.
                    for k in 1..n {
                        let f = lower[k] / diag[k - 1];
                        diag[k] -= f * upper[k - 1];
                        rhs[k] -= f * rhs[k - 1];
                    }
                    rhs[n - 1] /= diag[n - 1];
                    for k in (0..n - 1).rev() {
                        rhs[k] = (rhs[k] - upper[k] * rhs[k + 1]) / diag[k];
                    }
                    for k in 0..n {
                        let (dl, g0) = (rhs[k], dir0[k]);
                        for (p, s) in [(k, -1.0), (k + 1, 1.0)] {
                            let wp = inv_mass(p);
                            x[p][0] += s * wp * dl * g0[0];
                            x[p][1] += s * wp * dl * g0[1];
                        }
                    }
                }
                prev = start_pos;
            }
            if frame % 15 == 0 {
                out.frames.push(x.clone());
            }
        }
        out
    }

    /// The reference rope under `s` (at 60 Hz), against its converged run: the RMS distance
    /// (m) of every point, four times a second, as `error`.
    pub fn rope(s: &Settings, start: RopeStart, seconds: f32, converged: &Trajectory) -> Outcome {
        let (t, per_frame) = rope_trajectory(s, start, Vec2::zeros(), seconds, 15);
        Outcome {
            error: t.rms_distance(converged),
            second: f64::NAN,
            time_per_frame: per_frame,
        }
    }

    /// A blob of 24 points (r = 0.3 m) set at rest on the ground, undamped, for `seconds`:
    /// the largest relative error of its area against its target at any frame.
    pub fn blob_at_rest(s: &Settings, seconds: f32) -> Outcome {
        let (mut w, l) = s.world();
        l.add_ground(&mut w, 0.0, Material::default())
            .expect("valid plane");
        let blob = scene::blob(
            &mut w,
            l.links,
            l.areas,
            &BlobSpec::new(vec2(0.0, 0.3), 0.3, 24),
        )
        .expect("valid blob");
        let frames = (seconds * s.frame_rate) as usize;
        let mut worst = 0.0f64;
        let spent = run(&mut w, s.dt(), frames, |w| {
            let a = w.stage(l.areas).expect("areas");
            let area = a.area(w.points(), blob.area).expect("blob") as f64;
            let target = a.target_area(blob.area).expect("blob") as f64;
            worst = worst.max((area / target - 1.0).abs());
        });
        outcome(worst, f64::NAN, spent, frames)
    }

    /// An arm of 8 segments of 0.15 m, pinned at the origin, reaching under gravity (damped
    /// at 4 /s) for the fixed target (0.6, 0.8) m for two seconds: the mean distance (m)
    /// from its tip to the target over the last half second.
    pub fn ik_reach(s: &Settings) -> Outcome {
        let (mut w, l) = s.world_with(vec2(0.0, -9.81), Damping::from_rate(4.0).expect("valid"));
        let target = vec2(0.6, 0.8);
        let spec = ArmSpec {
            target,
            ..ArmSpec::new(vec2(0.0, 0.0), 8, 0.15)
        };
        let arm = scene::arm(&mut w, l.links, l.chains, &spec).expect("valid arm");
        let frames = (2.0 * s.frame_rate) as usize;
        let tail = ((0.5 * s.frame_rate) as usize).clamp(1, frames);
        let (mut frame, mut sum) = (0usize, 0.0f64);
        let spent = run(&mut w, s.dt(), frames, |w| {
            frame += 1;
            if frame > frames - tail {
                let tip = w.points().position(arm.points.end - 1).expect("tip");
                sum += (tip - target).norm() as f64;
            }
        });
        outcome(sum / tail as f64, f64::NAN, spent, frames)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_amplitude_period_is_two_pi_sqrt_l_over_g() {
        let t = pendulum_period(1.0, 9.81, 1e-6);
        assert!((t - 2.0 * PI * (1.0f64 / 9.81).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn elliptic_k_matches_tabulated_values() {
        // K(sin 45 deg) = 1.854074677301372 (Abramowitz & Stegun, table 17.1).
        assert!(
            (elliptic_k(std::f64::consts::FRAC_1_SQRT_2) - 1.854_074_677_301_372).abs() < 1e-12
        );
        assert_eq!(elliptic_k(0.0), PI / 2.0);
    }
}
