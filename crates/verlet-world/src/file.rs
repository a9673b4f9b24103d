//! Scene files: a world written down in JSON and built in one call (feature `serde`).
//!
//! ```
//! use verlet_world::file::{self, Limits};
//!
//! let text = r#"{
//!   "world": { "substeps": 8, "iterations": 2 },
//!   "bodies": [
//!     { "rope": { "start": [0, 2], "end": [1, 2], "segments": 10 } },
//!     { "blob": { "centre": [0.5, 0.5], "radius": 0.3, "points": 24 } }
//!   ],
//!   "planes": [ { "normal": [0, 1], "point": [0, 0] } ]
//! }"#;
//! let mut loaded = file::load_str(text, &Limits::default())?;
//! assert_eq!(loaded.world.points().len(), 11 + 24);
//! for _ in 0..60 {
//!     loaded.step(1.0 / 60.0)?;
//! }
//! // A file with a mistake gets an error that says where.
//! let bad = "{\n  \"bodies\": [ { \"rope\": { \"segmnts\": 10 } } ]\n}";
//! let e = file::load_str(bad, &Limits::default()).unwrap_err();
//! assert!(e.to_string().starts_with("line 2, column"), "{e}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Why JSON
//!
//! Scenes are as often written by programs (a level editor, a script, a test) as by hand, and
//! every language reads and writes JSON; `serde_json` reports the line and column of every
//! syntax and type error; its grammar is small enough that an error found after parsing (a
//! point index out of range, a limit passed) is located in the text too (see [`SceneError`]);
//! and it has no literal for NaN or infinity, so a number in a file is finite unless it
//! overflows `f32` and becomes infinite, which every builder refuses where it needs a
//! finite value (a limit link's `max` may be infinite: no maximum). RON reads better by hand (comments, bare
//! enum names) but few tools outside Rust read it; the generators below keep JSON files short.
//!
//! # The format
//!
//! A scene is an object of five optional parts; every field of every part has a default, and
//! a field the format does not know is an error (so a typo is never silently ignored):
//!
//! - `world` ([`WorldSpec`]): gravity, substeps, iterations, damping, sleeping, projection.
//! - `run` ([`RunSpec`]): the frame length, the number of frames and the view `verlet run`
//!   draws.
//! - `bodies`: a list of [`Body`]: each a generator (`rope`, `cloth`, `blob`, `balloon`,
//!   `arm`, `block`, `jelly`), or `points`: points with any of the constraint kinds between
//!   them (links, bends, limits, areas, balloons, shapes, rods, handles, IK chains), indices
//!   counted from the body's first point.
//! - `planes` ([`PlaneSpec`]) and `colliders` ([`ColliderSpec`], parry2d shapes).
//!
//! Positions are `[x, y]` in m. `examples/scenes/` holds example files (`catalogue.json`
//! uses every kind); each is loaded by a test. [`Scene::to_json`] writes a scene back; loading what it writes gives the same
//! scene and the same world.
//!
//! # Hostile files
//!
//! [`Limits`] bounds what a file may ask for: its size in bytes (checked before it is read,
//! and the read stops at the limit), its points and its constraints (counted from the
//! generators' parameters, with arithmetic that cannot overflow, before anything is built).
//! A file past them is refused, with where it asks, before anything is allocated for what
//! it asks. The memory a load holds is then bounded twice over: parsing holds at most 36
//! bytes per byte of text, about 150 MB at the default 4 MiB (the worst case measured, 34.5
//! for a text of nothing but empty `points` bodies, by `tests/allocation.rs`; a body counts
//! as a constraint, so such a list is bounded too), and the world built holds no
//! more points and constraints than the limits allow. Raise them for bigger scenes.

mod locate;

use std::fmt;
use std::ops::Range;
use std::path::Path;

use serde::{Deserialize, Serialize};
use verlet_collide::parry::shape::SharedShape;
use verlet_collide::{Bodies, Collider, Colliders, Material, Outline, Plane, Planes};
use verlet_constraints::{
    Area, AreaConstraints, Balloons, Bend, BendConstraints, DistanceConstraints, Gas, Handle,
    Handles, Limit, LimitLinks, Link, Match, Projection, Rods, ShapeMatching, Tethers,
};
use verlet_core::math::{Isometry2, Point2, Vec2};
use verlet_core::{Damping, Point};
use verlet_ik::IkChains;

use crate::error::WorldError;
use crate::scene::{
    self, ArmSpec, BalloonSpec, BlobSpec, BlockSpec, ClothSpec, JellySpec, RopeSpec,
};
use crate::world::{Sleep, StageHandle, World, WorldConfig};

/// The largest scene file [`Limits::default`] reads: 4 MiB, a scene of some 100,000 points
/// listed one by one.
pub const DEFAULT_MAX_BYTES: usize = 4 << 20;
/// The most points a scene may ask for under [`Limits::default`]: 2^20, 1,048,576.
pub const DEFAULT_MAX_POINTS: usize = 1 << 20;
/// The most constraints (links, bends, polygons, shapes, handles, chains, bodies, collider
/// vertices) a scene may ask for under [`Limits::default`]: 2^22, 4,194,304.
pub const DEFAULT_MAX_CONSTRAINTS: usize = 1 << 22;

/// What a scene file may ask for. A file past any of them is refused before anything is
/// allocated for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// The largest file, in bytes (default [`DEFAULT_MAX_BYTES`]).
    pub max_bytes: usize,
    /// The most points (default [`DEFAULT_MAX_POINTS`]).
    pub max_points: usize,
    /// The most constraints of all kinds together (default [`DEFAULT_MAX_CONSTRAINTS`]).
    pub max_constraints: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_bytes: DEFAULT_MAX_BYTES,
            max_points: DEFAULT_MAX_POINTS,
            max_constraints: DEFAULT_MAX_CONSTRAINTS,
        }
    }
}

/// Where a scene went wrong. Every error found in a text names its line and column (from 1).
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is larger than [`Limits::max_bytes`]; nothing of it was read.
    #[error("the scene is {bytes} bytes, more than the limit of {limit} (Limits::max_bytes)")]
    TooLarge {
        /// Its size, in bytes.
        bytes: u64,
        /// The limit.
        limit: usize,
    },
    /// The text is not JSON, or not a scene: a syntax error, a field of the wrong type, a
    /// field the format does not know, a number too large for its type.
    #[error("line {line}, column {column}: {message}")]
    Syntax {
        /// The line, from 1.
        line: usize,
        /// The column, from 1.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// The scene asks for more than [`Limits`] allows; nothing was built.
    #[error(
        "{at}{path} asks for {requested} {what}, more than the limit of {limit} ({field}); raise it for bigger scenes"
    )]
    Limit {
        /// Where it asks, `line L, column C: ` when the scene came from a text.
        at: Location,
        /// The part of the scene that asks, e.g. `bodies[3]`.
        path: String,
        /// What it asks for: "points" or "constraints".
        what: &'static str,
        /// How many, in the whole scene up to and including this part.
        requested: u64,
        /// The limit.
        limit: usize,
        /// The field of [`Limits`] to raise.
        field: &'static str,
    },
    /// A part of the scene is refused by the builders: an index out of range, a value out
    /// of range or not finite, a body too small. Nothing was built.
    #[error("{at}{path}: {message}")]
    Invalid {
        /// Where, `line L, column C: ` when the scene came from a text.
        at: Location,
        /// The part of the scene, e.g. `bodies[2].links[5]`.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A step of the loaded scene was refused.
    #[error(transparent)]
    World(#[from] WorldError),
}

/// Where in a text a part of a scene is: a line and a column (from 1), or nowhere for a
/// scene built in code. Displays as `line L, column C: `, or as nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Location(pub Option<(usize, usize)>);

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some((line, column)) => write!(f, "line {line}, column {column}: "),
            None => Ok(()),
        }
    }
}

impl SceneError {
    /// The line and column the error points at, if it came from a text.
    pub fn line_column(&self) -> Option<(usize, usize)> {
        match self {
            SceneError::Syntax { line, column, .. } => Some((*line, *column)),
            SceneError::Limit { at, .. } | SceneError::Invalid { at, .. } => at.0,
            _ => None,
        }
    }

    /// The error with its path located in `text`.
    fn locate(mut self, text: &str) -> Self {
        if let SceneError::Limit { at, path, .. } | SceneError::Invalid { at, path, .. } = &mut self
        {
            *at = Location(Some(locate::line_column(text, path)));
        }
        self
    }
}

fn invalid(path: String, message: impl fmt::Display) -> SceneError {
    SceneError::Invalid {
        at: Location::default(),
        path,
        message: message.to_string(),
    }
}

/// A position or vector, `[x, y]`.
pub type Xy = [f32; 2];

fn v(p: Xy) -> Vec2 {
    Vec2::new(p[0], p[1])
}

// ----- the format -------------------------------------------------------------------------

/// A whole scene: what a scene file holds.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scene {
    /// The world's settings.
    pub world: WorldSpec,
    /// How `verlet run` steps and draws it.
    pub run: RunSpec,
    /// The bodies, built in order; their points are numbered in the same order.
    pub bodies: Vec<Body>,
    /// Half-planes.
    pub planes: Vec<PlaneSpec>,
    /// Fixed parry2d shapes.
    pub colliders: Vec<ColliderSpec>,
    /// Whether everything hung from pinned points by distance links gets tethers (long-range
    /// attachments, [`scene::tethers`]): no point may get farther from its nearest pin than
    /// its rest path along the links, so a cloth or rope cannot stretch at any budget. A
    /// tearing cloth (limit links) and a stiff rope (a rod) get none. Default false.
    pub tethers: bool,
}

/// The world's settings ([`WorldConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldSpec {
    /// m/s^2; default `[0, -9.81]`.
    pub gravity: Xy,
    /// Default 8.
    pub substeps: u32,
    /// Default 2.
    pub iterations: u32,
    /// Velocity damping, a rate per second ([`Damping::from_rate`]); default 0.
    pub damping: f32,
    /// The early-out tolerance in m ([`WorldConfig::tolerance`]); default none.
    pub tolerance: Option<f32>,
    /// Sleeping ([`WorldConfig::sleep`]); default none.
    pub sleep: Option<SleepSpec>,
    /// The projection of every constraint stage: `"xpbd"` (default), `"pbd"` or `"shake"`.
    pub projection: Projection,
}

impl Default for WorldSpec {
    fn default() -> Self {
        let c = WorldConfig::default();
        WorldSpec {
            gravity: [c.gravity.x, c.gravity.y],
            substeps: c.substeps,
            iterations: c.iterations,
            damping: 0.0,
            tolerance: None,
            sleep: None,
            projection: Projection::default(),
        }
    }
}

/// When bodies sleep ([`Sleep`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SleepSpec {
    /// m/s; default 0.01.
    pub speed: f32,
    /// s; default 0.5.
    pub time: f32,
    /// m; default 0.001.
    pub jitter: f32,
}

impl Default for SleepSpec {
    fn default() -> Self {
        let s = Sleep::default();
        SleepSpec {
            speed: s.speed,
            time: s.time,
            jitter: s.jitter,
        }
    }
}

/// How `verlet run` steps and draws the scene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSpec {
    /// The frame length, in s; default 1/60.
    pub dt: f32,
    /// Frames to run; default 240.
    pub frames: u32,
    /// The corners `[[x0, y0], [x1, y1]]` of the part of the world to draw, in m; default
    /// the box around every point, plane point and collider at the start, with a margin.
    pub view: Option<[Xy; 2]>,
}

impl Default for RunSpec {
    fn default() -> Self {
        RunSpec {
            dt: 1.0 / 60.0,
            frames: 240,
            view: None,
        }
    }
}

/// One body of a scene. A generator names a shape and its size; `points` lists points and
/// constraints one by one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Body {
    /// A straight rope ([`scene::rope`]); with `bend`, a stiff rope ([`scene::stiff_rope`]).
    Rope(RopeBody),
    /// A cloth hung from its top row ([`scene::cloth`]); with `tear`, one that tears
    /// ([`scene::tearable_cloth`]).
    Cloth(ClothBody),
    /// A ring around an area ([`scene::blob`]).
    Blob(BlobBody),
    /// A ring around a gas ([`scene::balloon`]).
    Balloon(BalloonBody),
    /// An arm reaching for a target by CCD ([`scene::arm`]).
    Arm(ArmBody),
    /// A lattice braced by links ([`scene::block`]).
    Block(BlockBody),
    /// A lattice held by shape matching ([`scene::jelly`]).
    Jelly(JellyBody),
    /// Points and constraints listed one by one (boxed: a list of small bodies stays small).
    Points(Box<PointsBody>),
}

/// A rope: see [`RopeSpec`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RopeBody {
    /// The first point; default `[0, 0]`.
    pub start: Xy,
    /// The last point; default `[1, 0]`.
    pub end: Xy,
    /// Links; default 10.
    pub segments: usize,
    /// kg per point; default 0.1.
    pub mass: f32,
    /// The last point's mass, in kg, if it differs; default none.
    pub end_mass: Option<f32>,
    /// Each point's radius, in m; default 0.
    pub radius: f32,
    /// Default true.
    pub pin_start: bool,
    /// Default false.
    pub pin_end: bool,
    /// The links; default rigid.
    pub link: Link,
    /// With a bend, the rope is a rod ([`Rods`]) that resists bending with this bend's
    /// compliance; default none.
    pub bend: Option<Bend>,
    /// With a material, the rope collides with the other bodies as an open outline.
    pub contact: Option<MaterialSpec>,
}

impl Default for RopeBody {
    fn default() -> Self {
        let r = RopeSpec::new(Vec2::zeros(), Vec2::x(), 10);
        RopeBody {
            start: [0.0, 0.0],
            end: [1.0, 0.0],
            segments: r.segments,
            mass: r.point_mass,
            end_mass: None,
            radius: r.radius,
            pin_start: r.pin_start,
            pin_end: r.pin_end,
            link: r.link,
            bend: None,
            contact: None,
        }
    }
}

/// A cloth: see [`ClothSpec`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClothBody {
    /// The top-left point; default `[0, 0]`.
    pub top_left: Xy,
    /// Points per row; default 10.
    pub columns: usize,
    /// Rows; default 10.
    pub rows: usize,
    /// m between neighbours; default 0.05.
    pub spacing: f32,
    /// kg per point; default 0.01.
    pub mass: f32,
    /// Whether each cell has its two diagonals; default false.
    pub shear: bool,
    /// The links; default rigid.
    pub link: Link,
    /// With a force in N, the links are limit links that break above it; default none.
    pub tear: Option<f32>,
}

impl Default for ClothBody {
    fn default() -> Self {
        let c = ClothSpec::new(Vec2::zeros(), 10, 10);
        ClothBody {
            top_left: [0.0, 0.0],
            columns: c.columns,
            rows: c.rows,
            spacing: c.spacing,
            mass: c.point_mass,
            shear: c.shear,
            link: c.link,
            tear: None,
        }
    }
}

/// A blob: see [`BlobSpec`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BlobBody {
    /// Default `[0, 0]`.
    pub centre: Xy,
    /// The ring's radius, in m; default 0.3.
    pub radius: f32,
    /// Points on the ring; default 24.
    pub points: usize,
    /// kg per point; default 0.05.
    pub mass: f32,
    /// Each point's collision radius, in m; default 0.
    pub point_radius: f32,
    /// The initial velocity, in m/s; default `[0, 0]`.
    pub velocity: Xy,
    /// The skin's links; default compliance 1e-4 m/N.
    pub skin: Link,
    /// The area; default incompressible at the ring's area.
    pub area: Area,
    /// With a material, the blob collides with the other bodies.
    pub contact: Option<MaterialSpec>,
}

impl Default for BlobBody {
    fn default() -> Self {
        let b = BlobSpec::new(Vec2::zeros(), 0.3, 24);
        BlobBody {
            centre: [0.0, 0.0],
            radius: b.radius,
            points: b.points,
            mass: b.point_mass,
            point_radius: b.point_radius,
            velocity: [0.0, 0.0],
            skin: b.link,
            area: b.area,
            contact: None,
        }
    }
}

/// A balloon: see [`BalloonSpec`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BalloonBody {
    /// Default `[0, 0]`.
    pub centre: Xy,
    /// The ring's radius, in m; default 0.3.
    pub radius: f32,
    /// Points on the ring; default 24.
    pub points: usize,
    /// kg per point; default 0.01.
    pub mass: f32,
    /// Each point's collision radius, in m; default 0.
    pub point_radius: f32,
    /// The skin's links; default compliance 1e-3 m/N.
    pub skin: Link,
    /// K; default 293.15.
    pub temperature: f32,
    /// N/m; default 1,000.
    pub ambient: f32,
    /// mol; default what fills the ring at the ambient pressure.
    pub amount: Option<f32>,
    /// With a material, the balloon collides with the other bodies.
    pub contact: Option<MaterialSpec>,
}

impl Default for BalloonBody {
    fn default() -> Self {
        let b = BalloonSpec::new(Vec2::zeros(), 0.3, 24);
        BalloonBody {
            centre: [0.0, 0.0],
            radius: b.radius,
            points: b.points,
            mass: b.point_mass,
            point_radius: b.point_radius,
            skin: b.skin,
            temperature: b.temperature,
            ambient: b.ambient,
            amount: b.amount,
            contact: None,
        }
    }
}

/// An arm: see [`ArmSpec`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmBody {
    /// Default `[0, 0]`.
    pub root: Xy,
    /// Default `[1, 0]`.
    pub direction: Xy,
    /// Default 6.
    pub segments: usize,
    /// m; default 0.2.
    pub segment_length: f32,
    /// kg per point; default 0.1.
    pub mass: f32,
    /// Default true.
    pub pin_root: bool,
    /// The target; default the tip.
    pub target: Option<Xy>,
    /// With an orbit, the target circles instead of standing still.
    pub orbit: Option<Orbit>,
}

impl Default for ArmBody {
    fn default() -> Self {
        let a = ArmSpec::new(Vec2::zeros(), 6, 0.2);
        ArmBody {
            root: [0.0, 0.0],
            direction: [1.0, 0.0],
            segments: a.segments,
            segment_length: a.segment_length,
            mass: a.point_mass,
            pin_root: a.pin_root,
            target: None,
            orbit: None,
        }
    }
}

/// A target moving on a circle: at time `t` it is at
/// `centre + radius (cos(rate t + phase), sin(rate t + phase))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Orbit {
    /// Default `[0, 0]`.
    pub centre: Xy,
    /// m; default 0.5.
    pub radius: f32,
    /// rad/s, counter-clockwise; default 1.
    pub rate: f32,
    /// rad; default 0.
    pub phase: f32,
}

impl Default for Orbit {
    fn default() -> Self {
        Orbit {
            centre: [0.0, 0.0],
            radius: 0.5,
            rate: 1.0,
            phase: 0.0,
        }
    }
}

impl Orbit {
    fn at(&self, time: f64) -> Vec2 {
        let a = (f64::from(self.rate) * time + f64::from(self.phase)) as f32;
        v(self.centre) + Vec2::new(a.cos(), a.sin()) * self.radius
    }

    fn check(&self, path: &str) -> Result<(), SceneError> {
        let all = [
            self.centre[0],
            self.centre[1],
            self.radius,
            self.rate,
            self.phase,
        ];
        if all.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(invalid(
                format!("{path}.orbit"),
                "every value must be finite",
            ))
        }
    }
}

/// A block: see [`BlockSpec`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BlockBody {
    /// The bottom-left point; default `[0, 0]`.
    pub origin: Xy,
    /// Default 4.
    pub columns: usize,
    /// Default 4.
    pub rows: usize,
    /// m; default 0.1.
    pub spacing: f32,
    /// rad, counter-clockwise about `origin`; default 0.
    pub angle: f32,
    /// kg per point; default 0.1.
    pub mass: f32,
    /// Each point's collision radius, in m; default 0.
    pub point_radius: f32,
    /// The links; default rigid.
    pub link: Link,
}

impl Default for BlockBody {
    fn default() -> Self {
        let b = BlockSpec::new(Vec2::zeros(), 4, 4);
        BlockBody {
            origin: [0.0, 0.0],
            columns: b.columns,
            rows: b.rows,
            spacing: b.spacing,
            angle: b.angle,
            mass: b.point_mass,
            point_radius: b.point_radius,
            link: b.link,
        }
    }
}

/// A jelly block: see [`JellySpec`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JellyBody {
    /// The bottom-left point; default `[0, 0]`.
    pub origin: Xy,
    /// Default 6.
    pub columns: usize,
    /// Default 4.
    pub rows: usize,
    /// m; default 0.05.
    pub spacing: f32,
    /// kg per point; default 0.02.
    pub mass: f32,
    /// Each point's collision radius, in m; default 0.
    pub point_radius: f32,
    /// The shape's spring: see [`MatchSpec`]; default 5 Hz.
    pub shape: MatchSpec,
    /// With a size, overlapping clusters of that many points a side instead of one shape.
    pub cluster: Option<usize>,
}

impl Default for JellyBody {
    fn default() -> Self {
        let j = JellySpec::new(Vec2::zeros(), 6, 4);
        JellyBody {
            origin: [0.0, 0.0],
            columns: j.columns,
            rows: j.rows,
            spacing: j.spacing,
            mass: j.point_mass,
            point_radius: j.point_radius,
            shape: MatchSpec {
                frequency: Some(j.shape.frequency),
                stiffness: j.shape.stiffness,
            },
            cluster: j.cluster,
        }
    }
}

/// Points and constraints listed one by one. Every index counts from the body's first
/// point.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PointsBody {
    /// The points.
    pub points: Vec<PointSpec>,
    /// Distance constraints, each between 2 points.
    pub links: Vec<Item<Link>>,
    /// Bends, each over 3 points (the middle one the joint).
    pub bends: Vec<Item<Bend>>,
    /// Limit links, each between 2 points.
    pub limits: Vec<Item<LimitSpec>>,
    /// Area polygons, each of at least 3 points counter-clockwise.
    pub areas: Vec<Item<Area>>,
    /// Gas balloons, each a polygon of at least 3 points counter-clockwise.
    pub balloons: Vec<Item<GasSpec>>,
    /// Shape-matched groups, each of at least 2 points.
    pub shapes: Vec<Item<MatchSpec>>,
    /// Rods, each a chain of at least 3 points.
    pub rods: Vec<RodSpec>,
    /// Drag handles, one point each.
    pub handles: Vec<HandleSpec>,
    /// IK chains, root first.
    pub chains: Vec<ChainSpec>,
    /// With an outline and a material, the points collide with the other bodies.
    pub contact: Option<ContactSpec>,
}

/// One point of a [`PointsBody`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PointSpec {
    /// Where it is; default `[0, 0]`.
    pub at: Xy,
    /// kg; default 1.
    pub mass: f32,
    /// Collision radius, m; default 0.
    pub radius: f32,
    /// Default false.
    pub pinned: bool,
    /// m/s; default `[0, 0]`.
    pub velocity: Xy,
}

impl Default for PointSpec {
    fn default() -> Self {
        PointSpec {
            at: [0.0, 0.0],
            mass: 1.0,
            radius: 0.0,
            pinned: false,
            velocity: [0.0, 0.0],
        }
    }
}

/// One constraint of a [`PointsBody`]: the points it acts on and its parameters (`with`,
/// default the kind's default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Item<P> {
    /// Its points, counted from the body's first.
    pub points: Vec<usize>,
    /// Its parameters.
    #[serde(default)]
    pub with: P,
}

/// A limit link ([`Limit`]): at least `min` and at most `max` m apart. With neither, it
/// holds the points at their distance in the file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimitSpec {
    /// m; default none.
    pub min: Option<f32>,
    /// m; default none.
    pub max: Option<f32>,
    /// m/N (XPBD); default 0.
    pub compliance: f32,
    /// In [0, 1] (PBD); default 1.
    pub stiffness: f32,
    /// N; default none (it never breaks).
    pub break_force: Option<f32>,
}

impl Default for LimitSpec {
    fn default() -> Self {
        LimitSpec {
            min: None,
            max: None,
            compliance: 0.0,
            stiffness: 1.0,
            break_force: None,
        }
    }
}

/// A gas ([`Gas`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GasSpec {
    /// mol; default what fills the polygon at the ambient pressure.
    pub amount: Option<f32>,
    /// K; default 293.15.
    pub temperature: f32,
    /// N/m; default 1,000.
    pub ambient: f32,
}

impl Default for GasSpec {
    fn default() -> Self {
        let b = BalloonSpec::new(Vec2::zeros(), 1.0, 3);
        GasSpec {
            amount: None,
            temperature: b.temperature,
            ambient: b.ambient,
        }
    }
}

/// A shape's spring ([`Match`]): `frequency` in Hz for XPBD (none: rigid), `stiffness` in
/// [0, 1] for PBD.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatchSpec {
    /// Hz; default none (rigid).
    pub frequency: Option<f32>,
    /// Default 1.
    pub stiffness: f32,
}

impl Default for MatchSpec {
    fn default() -> Self {
        MatchSpec {
            frequency: None,
            stiffness: 1.0,
        }
    }
}

impl MatchSpec {
    fn get(&self) -> Match {
        let m = self
            .frequency
            .map_or_else(Match::rigid, Match::with_frequency);
        m.with_stiffness(self.stiffness)
    }
}

/// A rod ([`Rods`]): a chain of points, its links and its bends.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RodSpec {
    /// Its points, in order.
    pub points: Vec<usize>,
    /// Default rigid.
    pub link: Link,
    /// Default rigid.
    pub bend: Bend,
}

/// A drag handle ([`Handles::grab`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HandleSpec {
    /// The point it holds.
    pub point: usize,
    /// Where it pulls the point; default where the point is.
    pub target: Option<Xy>,
    /// m/N (XPBD); default 0.
    pub compliance: f32,
    /// In [0, 1] (PBD); default 1.
    pub stiffness: f32,
}

impl Default for HandleSpec {
    fn default() -> Self {
        HandleSpec {
            point: 0,
            target: None,
            compliance: 0.0,
            stiffness: 1.0,
        }
    }
}

/// An IK chain ([`IkChains::add`]).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChainSpec {
    /// Its points, root first.
    pub points: Vec<usize>,
    /// The target; default the last point.
    pub target: Option<Xy>,
    /// With an orbit, the target circles.
    pub orbit: Option<Orbit>,
}

/// How a [`PointsBody`] collides with the other bodies ([`Bodies`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactSpec {
    /// `"closed"` (a counter-clockwise ring, default), `"open"` (a polyline) or `"loose"`
    /// (separate discs): the body's points, in order.
    pub outline: OutlineSpec,
    /// Default: no bounce, no friction.
    pub material: MaterialSpec,
}

impl Default for ContactSpec {
    fn default() -> Self {
        ContactSpec {
            outline: OutlineSpec::Closed,
            material: MaterialSpec::default(),
        }
    }
}

/// [`Outline`], as a file names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutlineSpec {
    /// [`Outline::Closed`].
    Closed,
    /// [`Outline::Open`].
    Open,
    /// [`Outline::Points`].
    Loose,
}

/// A contact material ([`Material`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MaterialSpec {
    /// In [0, 1]; default 0.
    pub restitution: f32,
    /// The approach speed below which nothing bounces, in m/s; default 0.5.
    pub threshold: f32,
    /// `[static, kinetic]`, kinetic no more than static; default `[0, 0]`.
    pub friction: Xy,
}

impl Default for MaterialSpec {
    fn default() -> Self {
        let m = Material::default();
        MaterialSpec {
            restitution: m.restitution(),
            threshold: m.restitution_threshold(),
            friction: [m.static_friction(), m.kinetic_friction()],
        }
    }
}

impl MaterialSpec {
    fn get(&self) -> Result<Material, WorldError> {
        Ok(Material::new(self.restitution)?
            .with_restitution_threshold(self.threshold)?
            .with_friction(self.friction[0], self.friction[1])?)
    }
}

/// A half-plane ([`Plane::new`]): the side `normal` points to is outside.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlaneSpec {
    /// Default `[0, 1]`: the ground.
    pub normal: Xy,
    /// A point on it; default `[0, 0]`.
    pub point: Xy,
    /// Default: no bounce, no friction.
    pub material: MaterialSpec,
}

impl Default for PlaneSpec {
    fn default() -> Self {
        PlaneSpec {
            normal: [0.0, 1.0],
            point: [0.0, 0.0],
            material: MaterialSpec::default(),
        }
    }
}

/// A fixed parry2d shape ([`Collider`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColliderSpec {
    /// The shape, in its own frame.
    pub shape: ShapeSpec,
    /// Where its frame's origin is; default `[0, 0]`.
    #[serde(default)]
    pub at: Xy,
    /// rad, counter-clockwise; default 0.
    #[serde(default)]
    pub angle: f32,
    /// Default: no bounce, no friction.
    #[serde(default)]
    pub material: MaterialSpec,
    /// With a motion, the collider is kinematic: it moves at this velocity, carrying what
    /// rests on it; default none (static).
    #[serde(default)]
    pub motion: Option<MotionSpec>,
}

/// A kinematic collider's velocity ([`Collider::kinematic`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionSpec {
    /// m/s; default `[0, 0]`.
    pub linear: Xy,
    /// rad/s about the collider's origin, counter-clockwise; default 0.
    pub angular: f32,
}

/// A shape of a collider.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// A disc.
    Ball {
        /// m.
        radius: f32,
    },
    /// A box of half-extents `[hx, hy]` m.
    Cuboid {
        /// m.
        half: Xy,
    },
    /// A capsule along y: a segment of half-length `half_height` m, rounded by `radius` m.
    Capsule {
        /// m.
        half_height: f32,
        /// m.
        radius: f32,
    },
    /// A segment.
    Segment {
        /// One end.
        a: Xy,
        /// The other.
        b: Xy,
    },
    /// The convex hull of at least 3 points.
    Polygon {
        /// Its points.
        points: Vec<Xy>,
    },
    /// A chain of segments through at least 2 points: terrain.
    Polyline {
        /// Its points.
        points: Vec<Xy>,
    },
}

impl ShapeSpec {
    fn vertices(&self) -> usize {
        match self {
            ShapeSpec::Polygon { points } | ShapeSpec::Polyline { points } => points.len(),
            _ => 1,
        }
    }

    fn get(&self) -> Result<SharedShape, String> {
        let finite = |x: &[f32]| x.iter().all(|x| x.is_finite());
        let positive = |x: f32| x.is_finite() && x > 0.0;
        let pts = |p: &[Xy]| {
            p.iter()
                .map(|p| Point2::new(p[0], p[1]))
                .collect::<Vec<_>>()
        };
        let flat = |p: &[Xy]| p.iter().all(|p| finite(p));
        match self {
            ShapeSpec::Ball { radius } if positive(*radius) => Ok(SharedShape::ball(*radius)),
            ShapeSpec::Cuboid { half } if positive(half[0]) && positive(half[1]) => {
                Ok(SharedShape::cuboid(half[0], half[1]))
            }
            ShapeSpec::Capsule {
                half_height,
                radius,
            } if positive(*half_height) && positive(*radius) => {
                Ok(SharedShape::capsule_y(*half_height, *radius))
            }
            ShapeSpec::Segment { a, b } if finite(a) && finite(b) && a != b => Ok(
                SharedShape::segment(Point2::new(a[0], a[1]), Point2::new(b[0], b[1])),
            ),
            ShapeSpec::Polygon { points } if points.len() >= 3 && flat(points) => {
                SharedShape::convex_hull(&pts(points))
                    .ok_or_else(|| "the polygon's points have no area".to_string())
            }
            ShapeSpec::Polyline { points } if points.len() >= 2 && flat(points) => {
                Ok(SharedShape::polyline(pts(points), None))
            }
            other => Err(format!(
                "{other:?} is not a shape: sizes must be finite and > 0, points finite and \
                 distinct, a polygon of at least 3 points and a polyline of at least 2"
            )),
        }
    }
}

// ----- reading and writing ----------------------------------------------------------------

impl Scene {
    /// Reads a scene from JSON text, refused when longer than [`Limits::max_bytes`].
    pub fn from_json(text: &str, limits: &Limits) -> Result<Scene, SceneError> {
        if text.len() > limits.max_bytes {
            return Err(SceneError::TooLarge {
                bytes: text.len() as u64,
                limit: limits.max_bytes,
            });
        }
        serde_json::from_str(text).map_err(|e| {
            let message = e.to_string();
            let suffix = format!(" at line {} column {}", e.line(), e.column());
            SceneError::Syntax {
                line: e.line(),
                column: e.column(),
                message: message
                    .strip_suffix(&suffix)
                    .unwrap_or(&message)
                    .to_string(),
            }
        })
    }

    /// The scene as JSON, indented: what [`Scene::from_json`] reads back to the same scene.
    pub fn to_json(&self) -> String {
        // Every number of a scene is an f32, and serde_json writes the shortest decimal that
        // reads back to the same bits; a non-finite value would be written as null and be
        // refused on reading, but a scene that holds one builds no world either.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// How many points and constraints the scene asks for, checked against `limits` body by
    /// body with arithmetic that cannot overflow; the error names the first part past one.
    pub fn check_limits(&self, limits: &Limits) -> Result<(u64, u64), SceneError> {
        let (mut points, mut constraints) = (0u64, 0u64);
        for (k, body) in self.bodies.iter().enumerate() {
            let (p, c) = body.size();
            points = points.saturating_add(p);
            // A body counts as one constraint more, so that a list of empty ones is bounded
            // too.
            constraints = constraints.saturating_add(c).saturating_add(1);
            let path = || format!("bodies[{k}]");
            check_limit(
                path,
                "points",
                points,
                limits.max_points,
                "Limits::max_points",
            )?;
            check_limit(
                path,
                "constraints",
                constraints,
                limits.max_constraints,
                "Limits::max_constraints",
            )?;
        }
        for (k, c) in self.colliders.iter().enumerate() {
            constraints = constraints.saturating_add(c.shape.vertices() as u64);
            check_limit(
                || format!("colliders[{k}]"),
                "constraints",
                constraints,
                limits.max_constraints,
                "Limits::max_constraints",
            )?;
        }
        let planes = self.planes.len() as u64;
        // Tethers: at most one a point.
        let tethers = if self.tethers { points } else { 0 };
        constraints = constraints.saturating_add(planes).saturating_add(tethers);
        check_limit(
            || "planes".to_string(),
            "constraints",
            constraints,
            limits.max_constraints,
            "Limits::max_constraints",
        )?;
        Ok((points, constraints))
    }
}

fn check_limit(
    path: impl FnOnce() -> String,
    what: &'static str,
    requested: u64,
    limit: usize,
    field: &'static str,
) -> Result<(), SceneError> {
    if requested <= limit as u64 {
        return Ok(());
    }
    Err(SceneError::Limit {
        at: Location::default(),
        path: path(),
        what,
        requested,
        limit,
        field,
    })
}

/// `a * b` in u64, saturating: the sizes a file asks for may be anything.
fn times(a: usize, b: usize) -> u64 {
    (a as u64).saturating_mul(b as u64)
}

impl Body {
    /// The points and constraints the body asks for, saturating.
    fn size(&self) -> (u64, u64) {
        let grid = |c: usize, r: usize| times(c, r);
        match self {
            Body::Rope(r) => (times(r.segments, 1).saturating_add(1), times(r.segments, 2)),
            Body::Cloth(c) => {
                let n = grid(c.columns, c.rows);
                (n, n.saturating_mul(if c.shear { 4 } else { 2 }))
            }
            Body::Blob(b) => (b.points as u64, times(b.points, 1).saturating_add(2)),
            Body::Balloon(b) => (b.points as u64, times(b.points, 1).saturating_add(2)),
            Body::Arm(a) => {
                let n = times(a.segments, 1).saturating_add(1);
                (n, n)
            }
            Body::Block(b) => {
                let n = grid(b.columns, b.rows);
                (n, n.saturating_mul(4))
            }
            Body::Jelly(j) => {
                let n = grid(j.columns, j.rows);
                (n, n.saturating_mul(2))
            }
            Body::Points(p) => {
                let lists = [
                    p.links.len(),
                    p.bends.len(),
                    p.limits.len(),
                    p.areas.len(),
                    p.balloons.len(),
                    p.shapes.len(),
                    p.rods.len(),
                    p.handles.len(),
                    p.chains.len(),
                ];
                (p.points.len() as u64, lists.iter().map(|&n| n as u64).sum())
            }
        }
    }
}

/// Reads and builds the scene file at `path`. Its size is checked against
/// [`Limits::max_bytes`] before it is read, and it is read no further than the limit.
pub fn load_path(path: impl AsRef<Path>, limits: &Limits) -> Result<Loaded, SceneError> {
    let text = read_path(path.as_ref(), limits)?;
    load_str(&text, limits)
}

/// The text of the file at `path`, refused unread when larger than [`Limits::max_bytes`].
pub fn read_path(path: &Path, limits: &Limits) -> Result<String, SceneError> {
    use std::io::Read;
    let io = |source| SceneError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let bytes = file.metadata().map_err(io)?.len();
    if bytes > limits.max_bytes as u64 {
        return Err(SceneError::TooLarge {
            bytes,
            limit: limits.max_bytes,
        });
    }
    let mut text = String::new();
    // A file that grew since its size was read is still read no further than the limit.
    file.take(limits.max_bytes as u64 + 1)
        .read_to_string(&mut text)
        .map_err(io)?;
    if text.len() > limits.max_bytes {
        return Err(SceneError::TooLarge {
            bytes: text.len() as u64,
            limit: limits.max_bytes,
        });
    }
    Ok(text)
}

/// Reads and builds a scene from JSON text; every error names its line and column.
pub fn load_str(text: &str, limits: &Limits) -> Result<Loaded, SceneError> {
    let scene = Scene::from_json(text, limits)?;
    scene.build(limits).map_err(|e| e.locate(text))
}

// ----- building ---------------------------------------------------------------------------

/// The stages a loaded scene uses; a kind the scene does not use has no stage, and costs
/// nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Stages {
    /// Gas balloons.
    pub balloons: Option<StageHandle<Balloons>>,
    /// Distance constraints.
    pub links: Option<StageHandle<DistanceConstraints>>,
    /// Rods.
    pub rods: Option<StageHandle<Rods>>,
    /// Bends.
    pub bends: Option<StageHandle<BendConstraints>>,
    /// Limit links.
    pub limits: Option<StageHandle<LimitLinks>>,
    /// Area polygons.
    pub areas: Option<StageHandle<AreaConstraints>>,
    /// Shape matching.
    pub shapes: Option<StageHandle<ShapeMatching>>,
    /// Drag handles.
    pub handles: Option<StageHandle<Handles>>,
    /// IK chains.
    pub chains: Option<StageHandle<IkChains>>,
    /// Half-planes.
    pub planes: Option<StageHandle<Planes>>,
    /// Fixed shapes.
    pub colliders: Option<StageHandle<Colliders>>,
    /// Contacts between bodies.
    pub bodies: Option<StageHandle<Bodies>>,
    /// Tethers ([`Scene::tethers`]).
    pub tethers: Option<StageHandle<Tethers>>,
}

/// What one body of a scene became.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Built {
    /// Its kind, as the file names it (`"rope"`, `"cloth"`, ...).
    pub kind: &'static str,
    /// Its points.
    pub points: Range<usize>,
    /// Its distance constraints in [`Stages::links`] (empty if none).
    pub links: Range<usize>,
    /// Whether those links are rigid (compliance 0): their stretch is error.
    pub rigid: bool,
    /// Its polygon in [`Stages::areas`], for a blob.
    pub area: Option<usize>,
    /// Its chains in [`Stages::chains`].
    pub chains: Range<usize>,
}

/// A scene built: its world, its stages, its bodies, and the targets that move.
#[derive(Debug)]
pub struct Loaded {
    /// The world, ready to step.
    pub world: World,
    /// Its stages.
    pub stages: Stages,
    /// What each body of the scene became, in order.
    pub bodies: Vec<Built>,
    /// How the scene asks to be run.
    pub run: RunSpec,
    /// The chains whose targets circle.
    orbits: Vec<(usize, Orbit)>,
}

impl Loaded {
    /// Moves every circling target to where it is at the world's time, then steps one frame
    /// of `dt` s.
    pub fn step(&mut self, dt: f32) -> Result<(), WorldError> {
        self.aim()?;
        self.world.step(dt)
    }

    /// Sets every circling target to where it is at the world's time.
    fn aim(&mut self) -> Result<(), WorldError> {
        let (Some(chains), false) = (self.stages.chains, self.orbits.is_empty()) else {
            return Ok(());
        };
        let time = self.world.time();
        let orbits = &self.orbits;
        self.world.edit_stage(chains, |c, _| {
            for (k, o) in orbits {
                c.set_target(*k, o.at(time))?;
            }
            Ok::<_, WorldError>(())
        })
    }
}

impl Scene {
    /// Builds the scene's world: checks [`Limits`] first, then builds body by body. An error
    /// names the part of the scene it is about; nothing is returned but the error.
    pub fn build(&self, limits: &Limits) -> Result<Loaded, SceneError> {
        self.check_limits(limits)?;
        let w = &self.world;
        let at = |path: &str| {
            let path = path.to_string();
            move |e: WorldError| invalid(path, e)
        };
        let sleep = w.sleep.map(|s| Sleep {
            speed: s.speed,
            time: s.time,
            jitter: s.jitter,
        });
        let config = WorldConfig {
            gravity: v(w.gravity),
            damping: Damping::from_rate(w.damping).map_err(|e| at("world.damping")(e.into()))?,
            substeps: w.substeps,
            iterations: w.iterations,
            tolerance: w.tolerance,
            sleep,
            max_points: limits.max_points,
        };
        let mut world = World::new(config).map_err(at("world"))?;
        let r = &self.run;
        if !(r.dt.is_finite() && r.dt > 0.0) {
            return Err(invalid("run.dt".into(), format!("{} s is not > 0", r.dt)));
        }
        if r.frames == 0 {
            return Err(invalid("run.frames".into(), "a run of no frames"));
        }
        world.check_time_step(r.dt).map_err(at("run.dt"))?;
        if r.view.is_some_and(|[a, b]| {
            !(a.iter().chain(&b).all(|x| x.is_finite()) && a[0] < b[0] && a[1] < b[1])
        }) {
            return Err(invalid(
                "run.view".into(),
                "the view's corners must be finite, the first below and left of the second",
            ));
        }
        let stages = self.add_stages(&mut world).map_err(at("world"))?;
        let mut loaded = Loaded {
            world,
            stages,
            bodies: Vec::with_capacity(self.bodies.len()),
            run: self.run,
            orbits: Vec::new(),
        };
        for (k, body) in self.bodies.iter().enumerate() {
            let path = format!("bodies[{k}]");
            let built = body.build(&mut loaded, &path)?;
            loaded.bodies.push(built);
        }
        for (k, p) in self.planes.iter().enumerate() {
            let path = format!("planes[{k}]");
            let (Some(planes), plane) = (
                stages.planes,
                Plane::new(v(p.normal), v(p.point)).map_err(|e| invalid(path.clone(), e))?,
            ) else {
                continue;
            };
            let material = p.material.get().map_err(at(&path))?;
            loaded
                .world
                .edit_stage(planes, |s, _| Ok::<_, WorldError>(s.add(plane, material)))
                .map_err(at(&path))?;
        }
        for (k, c) in self.colliders.iter().enumerate() {
            let path = format!("colliders[{k}]");
            let shape = c
                .shape
                .get()
                .map_err(|e| invalid(format!("{path}.shape"), e))?;
            if !(c.at.iter().all(|x| x.is_finite()) && c.angle.is_finite()) {
                return Err(invalid(path, "its position and angle must be finite"));
            }
            let material = c.material.get().map_err(at(&path))?;
            let pose = Isometry2::new(v(c.at), c.angle);
            let collider = match c.motion {
                Some(m) => Collider::kinematic(shape, pose, v(m.linear), m.angular),
                None => Collider::new(shape, pose),
            }
            .map_err(|e| invalid(path.clone(), e))?
            .with_material(material);
            if let Some(colliders) = stages.colliders {
                loaded
                    .world
                    .edit_stage(colliders, |s, _| Ok::<_, WorldError>(s.add(collider)))
                    .map_err(at(&path))?;
            }
        }
        if let (true, Some(links)) = (self.tethers, stages.links) {
            let tethers = scene::tethers(&mut loaded.world, links).map_err(at("tethers"))?;
            loaded.stages.tethers = Some(tethers);
        }
        loaded.aim()?;
        Ok(loaded)
    }

    /// Adds the stages the scene uses, in the order they run within a phase: balloons
    /// before the links that hold their skins, contacts last.
    fn add_stages(&self, world: &mut World) -> Result<Stages, WorldError> {
        let p = self.world.projection;
        let uses = |f: fn(&Body) -> bool| self.bodies.iter().any(f);
        let mut s = Stages::default();
        if uses(|b| {
            matches!(b, Body::Balloon(_)) || matches!(b, Body::Points(p) if !p.balloons.is_empty())
        }) {
            s.balloons = Some(world.add_stage(Balloons::new())?);
        }
        if uses(|b| match b {
            Body::Rope(r) => r.bend.is_none(),
            Body::Cloth(c) => c.tear.is_none(),
            Body::Points(p) => !p.links.is_empty(),
            Body::Jelly(_) => false,
            _ => true,
        }) {
            s.links = Some(world.add_stage(DistanceConstraints::new(p))?);
        }
        if uses(|b| match b {
            Body::Rope(r) => r.bend.is_some(),
            Body::Points(p) => !p.rods.is_empty(),
            _ => false,
        }) {
            s.rods = Some(world.add_stage(Rods::new(p))?);
        }
        if uses(|b| matches!(b, Body::Points(p) if !p.bends.is_empty())) {
            s.bends = Some(world.add_stage(BendConstraints::new(p))?);
        }
        if uses(|b| match b {
            Body::Cloth(c) => c.tear.is_some(),
            Body::Points(p) => !p.limits.is_empty(),
            _ => false,
        }) {
            s.limits = Some(world.add_stage(LimitLinks::new(p))?);
        }
        if uses(Body::has_areas) {
            s.areas = Some(world.add_stage(AreaConstraints::new(p))?);
        }
        if uses(|b| match b {
            Body::Jelly(_) => true,
            Body::Points(p) => !p.shapes.is_empty(),
            _ => false,
        }) {
            s.shapes = Some(world.add_stage(ShapeMatching::new(p))?);
        }
        if uses(|b| matches!(b, Body::Points(p) if !p.handles.is_empty())) {
            s.handles = Some(world.add_stage(Handles::new(p))?);
        }
        if uses(|b| match b {
            Body::Arm(_) => true,
            Body::Points(p) => !p.chains.is_empty(),
            _ => false,
        }) {
            s.chains = Some(world.add_stage(IkChains::new())?);
        }
        if !self.planes.is_empty() {
            s.planes = Some(world.add_stage(Planes::new())?);
        }
        if !self.colliders.is_empty() {
            s.colliders = Some(world.add_stage(Colliders::new())?);
        }
        if uses(Body::has_contact) {
            s.bodies = Some(world.add_stage(Bodies::new())?);
        }
        Ok(s)
    }
}

/// The stage a body needs, which [`Scene::add_stages`] added because the body asked.
fn need<T>(stage: Option<StageHandle<T>>) -> Result<StageHandle<T>, SceneError> {
    stage.ok_or_else(|| invalid(String::new(), "a stage the scene needs was not added"))
}

impl Body {
    fn has_areas(&self) -> bool {
        match self {
            Body::Blob(_) => true,
            Body::Points(p) => !p.areas.is_empty(),
            _ => false,
        }
    }

    fn has_contact(&self) -> bool {
        match self {
            Body::Rope(r) => r.contact.is_some(),
            Body::Blob(b) => b.contact.is_some(),
            Body::Balloon(b) => b.contact.is_some(),
            Body::Points(p) => p.contact.is_some(),
            _ => false,
        }
    }

    fn kind(&self) -> &'static str {
        match self {
            Body::Rope(_) => "rope",
            Body::Cloth(_) => "cloth",
            Body::Blob(_) => "blob",
            Body::Balloon(_) => "balloon",
            Body::Arm(_) => "arm",
            Body::Block(_) => "block",
            Body::Jelly(_) => "jelly",
            Body::Points(_) => "points",
        }
    }

    fn build(&self, l: &mut Loaded, path: &str) -> Result<Built, SceneError> {
        let at = |e: WorldError| invalid(path.to_string(), e);
        let s = l.stages;
        let world = &mut l.world;
        let mut built = Built {
            kind: self.kind(),
            points: 0..0,
            links: 0..0,
            rigid: false,
            area: None,
            chains: 0..0,
        };
        let mut contact = None;
        match self {
            Body::Rope(r) => {
                let spec = RopeSpec {
                    start: v(r.start),
                    end: v(r.end),
                    segments: r.segments,
                    point_mass: r.mass,
                    radius: r.radius,
                    pin_start: r.pin_start,
                    pin_end: r.pin_end,
                    end_mass: r.end_mass,
                    link: r.link,
                };
                built.points = match r.bend {
                    Some(bend) => {
                        scene::stiff_rope(world, need(s.rods)?, &spec, bend)
                            .map_err(at)?
                            .points
                    }
                    None => {
                        let rope = scene::rope(world, need(s.links)?, &spec).map_err(at)?;
                        (built.links, built.rigid) = (rope.links, r.link.compliance == 0.0);
                        rope.points
                    }
                };
                contact = r.contact.map(|m| (Outline::Open, m));
            }
            Body::Cloth(c) => {
                let spec = ClothSpec {
                    spacing: c.spacing,
                    point_mass: c.mass,
                    shear: c.shear,
                    link: c.link,
                    ..ClothSpec::new(v(c.top_left), c.columns, c.rows)
                };
                built.points = match c.tear {
                    Some(force) => {
                        scene::tearable_cloth(world, need(s.limits)?, &spec, force)
                            .map_err(at)?
                            .points
                    }
                    None => {
                        let cloth = scene::cloth(world, need(s.links)?, &spec).map_err(at)?;
                        (built.links, built.rigid) = (cloth.links, c.link.compliance == 0.0);
                        cloth.points
                    }
                };
            }
            Body::Blob(b) => {
                let spec = BlobSpec {
                    point_mass: b.mass,
                    point_radius: b.point_radius,
                    velocity: v(b.velocity),
                    link: b.skin,
                    area: b.area,
                    ..BlobSpec::new(v(b.centre), b.radius, b.points)
                };
                let blob = scene::blob(world, need(s.links)?, need(s.areas)?, &spec).map_err(at)?;
                (built.points, built.links, built.area) =
                    (blob.points, blob.links, Some(blob.area));
                contact = b.contact.map(|m| (Outline::Closed, m));
            }
            Body::Balloon(b) => {
                let spec = BalloonSpec {
                    point_mass: b.mass,
                    point_radius: b.point_radius,
                    skin: b.skin,
                    temperature: b.temperature,
                    ambient: b.ambient,
                    amount: b.amount,
                    ..BalloonSpec::new(v(b.centre), b.radius, b.points)
                };
                let balloon =
                    scene::balloon(world, need(s.balloons)?, need(s.links)?, &spec).map_err(at)?;
                (built.points, built.links) = (balloon.points, balloon.links);
                contact = b.contact.map(|m| (Outline::Closed, m));
            }
            Body::Arm(a) => {
                let base = ArmSpec::new(v(a.root), a.segments, a.segment_length);
                let spec = ArmSpec {
                    direction: v(a.direction),
                    point_mass: a.mass,
                    pin_root: a.pin_root,
                    ..base
                };
                let tip = spec.root
                    + verlet_core::math::try_normalize(spec.direction).unwrap_or_default()
                        * (spec.segment_length * spec.segments as f32);
                let spec = ArmSpec {
                    target: a.target.map_or(tip, v),
                    ..spec
                };
                if let Some(o) = a.orbit {
                    o.check(path)?;
                }
                let arm = scene::arm(world, need(s.links)?, need(s.chains)?, &spec).map_err(at)?;
                if let Some(o) = a.orbit {
                    l.orbits.push((arm.chain, o));
                }
                (built.points, built.links, built.rigid) = (arm.points, arm.links, true);
                built.chains = arm.chain..arm.chain + 1;
            }
            Body::Block(b) => {
                let spec = BlockSpec {
                    spacing: b.spacing,
                    angle: b.angle,
                    point_mass: b.mass,
                    point_radius: b.point_radius,
                    link: b.link,
                    ..BlockSpec::new(v(b.origin), b.columns, b.rows)
                };
                let block = scene::block(world, need(s.links)?, &spec).map_err(at)?;
                (built.points, built.links) = (block.points, block.links);
                built.rigid = b.link.compliance == 0.0;
            }
            Body::Jelly(j) => {
                let spec = JellySpec {
                    spacing: j.spacing,
                    point_mass: j.mass,
                    point_radius: j.point_radius,
                    shape: j.shape.get(),
                    cluster: j.cluster,
                    ..JellySpec::new(v(j.origin), j.columns, j.rows)
                };
                built.points = scene::jelly(world, need(s.shapes)?, &spec)
                    .map_err(at)?
                    .points;
            }
            Body::Points(p) => {
                p.build(l, path, &mut built)?;
                contact = p.contact.map(|c| (c.outline.get(), c.material));
            }
        }
        if let Some((outline, material)) = contact {
            let material = material.get().map_err(at)?;
            let points = built.points.clone();
            l.world
                .edit_stage(need(s.bodies)?, |b, p| b.add(p, outline, points, material))
                .map_err(|e: WorldError| invalid(format!("{path}.contact"), e))?;
        }
        Ok(built)
    }
}

impl OutlineSpec {
    fn get(self) -> Outline {
        match self {
            OutlineSpec::Closed => Outline::Closed,
            OutlineSpec::Open => Outline::Open,
            OutlineSpec::Loose => Outline::Points,
        }
    }
}

/// Checks that every index of `points` is below `n` and that there are `count` of them
/// (`(min, max)`), returning them moved by `first`.
fn indices(
    points: &[usize],
    n: usize,
    first: usize,
    count: (usize, usize),
    path: &str,
) -> Result<Vec<usize>, SceneError> {
    if let Some(&bad) = points.iter().find(|&&i| i >= n) {
        return Err(invalid(
            path.to_string(),
            format!("point {bad} is out of range: the body has {n} points"),
        ));
    }
    if !(count.0..=count.1).contains(&points.len()) {
        let want = if count.0 == count.1 {
            format!("{}", count.0)
        } else if count.1 == usize::MAX {
            format!("at least {}", count.0)
        } else {
            format!("{} to {}", count.0, count.1)
        };
        return Err(invalid(
            path.to_string(),
            format!("takes {want} points, got {}", points.len()),
        ));
    }
    Ok(points.iter().map(|&i| i + first).collect())
}

/// A list of a [`PointsBody`]'s constraints: its name, each one's points, and how many
/// points each takes (at least, at most).
type Listed<'a> = (&'a str, Vec<&'a [usize]>, (usize, usize));

impl PointsBody {
    fn build(&self, l: &mut Loaded, path: &str, built: &mut Built) -> Result<(), SceneError> {
        let s = l.stages;
        let n = self.points.len();
        // Check every index before the first point is added.
        let lists: [Listed<'_>; 9] = [
            (
                "links",
                self.links.iter().map(|i| &i.points[..]).collect(),
                (2, 2),
            ),
            (
                "bends",
                self.bends.iter().map(|i| &i.points[..]).collect(),
                (3, 3),
            ),
            (
                "limits",
                self.limits.iter().map(|i| &i.points[..]).collect(),
                (2, 2),
            ),
            (
                "areas",
                self.areas.iter().map(|i| &i.points[..]).collect(),
                (3, usize::MAX),
            ),
            (
                "balloons",
                self.balloons.iter().map(|i| &i.points[..]).collect(),
                (3, usize::MAX),
            ),
            (
                "shapes",
                self.shapes.iter().map(|i| &i.points[..]).collect(),
                (2, usize::MAX),
            ),
            (
                "rods",
                self.rods.iter().map(|i| &i.points[..]).collect(),
                (3, usize::MAX),
            ),
            (
                "chains",
                self.chains.iter().map(|i| &i.points[..]).collect(),
                (2, usize::MAX),
            ),
            (
                "handles",
                self.handles
                    .iter()
                    .map(|h| std::slice::from_ref(&h.point))
                    .collect(),
                (1, 1),
            ),
        ];
        for (name, items, count) in &lists {
            for (k, pts) in items.iter().enumerate() {
                indices(pts, n, 0, *count, &format!("{path}.points.{name}[{k}]"))?;
            }
        }
        for (k, c) in self.chains.iter().enumerate() {
            if let Some(o) = c.orbit {
                o.check(&format!("{path}.points.chains[{k}]"))?;
            }
        }
        let pts: Vec<Point> = self
            .points
            .iter()
            .map(|p| {
                let pt = Point::new(v(p.at))
                    .with_mass(p.mass)
                    .with_radius(p.radius)
                    .with_velocity(v(p.velocity));
                if p.pinned { pt.pinned() } else { pt }
            })
            .collect();
        let at = |what: String| move |e: WorldError| invalid(what, e);
        let mark = l.world.points().len();
        let first = mark;
        let result = (|| {
            built.points = l
                .world
                .add_points(&pts)
                .map_err(at(format!("{path}.points.points")))?;
            let world = &mut l.world;
            let item = |name: &str, k: usize| format!("{path}.points.{name}[{k}]");
            let shift = |pts: &[usize]| pts.iter().map(|&i| i + first).collect::<Vec<_>>();
            if let Some(links) = s.links {
                let start = world.stage(links).map_err(at(path.into()))?.len();
                for (k, i) in self.links.iter().enumerate() {
                    let (a, b) = (i.points[0] + first, i.points[1] + first);
                    world
                        .edit_stage(links, |d, p| d.add(p, a, b, i.with))
                        .map_err(at(item("links", k)))?;
                }
                built.links = start..world.stage(links).map_err(at(path.into()))?.len();
                built.rigid = self.links.iter().all(|i| i.with.compliance == 0.0);
            }
            for (k, i) in self.bends.iter().enumerate() {
                let q = shift(&i.points);
                world
                    .edit_stage(need(s.bends)?, |d, p| d.add(p, q[0], q[1], q[2], i.with))
                    .map_err(at(item("bends", k)))?;
            }
            for (k, i) in self.limits.iter().enumerate() {
                let (a, b) = (i.points[0] + first, i.points[1] + first);
                let w = i.with;
                let limit = match (w.min, w.max) {
                    (None, None) => {
                        let d = v(self.points[i.points[1]].at) - v(self.points[i.points[0]].at);
                        Limit::exact(d.norm())
                    }
                    (min, max) => Limit::between(min.unwrap_or(0.0), max.unwrap_or(f32::INFINITY)),
                }
                .with_compliance(w.compliance)
                .with_stiffness(w.stiffness);
                let limit = match w.break_force {
                    Some(f) => limit.breaking_at(f),
                    None => limit,
                };
                world
                    .edit_stage(need(s.limits)?, |d, p| d.add(p, a, b, limit))
                    .map_err(at(item("limits", k)))?;
            }
            for (k, i) in self.areas.iter().enumerate() {
                let q = shift(&i.points);
                let k_area = world
                    .edit_stage(need(s.areas)?, |d, p| d.add(p, q, i.with))
                    .map_err(at(item("areas", k)))?;
                built.area.get_or_insert(k_area);
            }
            for (k, i) in self.balloons.iter().enumerate() {
                let q = shift(&i.points);
                let g = i.with;
                let ring: Vec<Vec2> = i.points.iter().map(|&j| v(self.points[j].at)).collect();
                let amount = g
                    .amount
                    .unwrap_or_else(|| Gas::amount_for(shoelace(&ring), g.temperature, g.ambient));
                let gas = Gas::new(amount, g.temperature).with_ambient(g.ambient);
                world
                    .edit_stage(need(s.balloons)?, |d, p| d.add(p, q, gas))
                    .map_err(at(item("balloons", k)))?;
            }
            for (k, i) in self.shapes.iter().enumerate() {
                let q = shift(&i.points);
                world
                    .edit_stage(need(s.shapes)?, |d, p| d.add(p, q, i.with.get()))
                    .map_err(at(item("shapes", k)))?;
            }
            for (k, r) in self.rods.iter().enumerate() {
                let q = shift(&r.points);
                world
                    .edit_stage(need(s.rods)?, |d, p| d.add(p, q, r.link, r.bend))
                    .map_err(at(item("rods", k)))?;
            }
            for (k, h) in self.handles.iter().enumerate() {
                let point = h.point + first;
                let target = h.target.map_or(v(self.points[h.point].at), v);
                let handle = Handle::with_compliance(h.compliance).with_stiffness(h.stiffness);
                world
                    .edit_stage(need(s.handles)?, |d, p| d.grab(p, point, target, handle))
                    .map_err(at(item("handles", k)))?;
            }
            let mut chains = None::<Range<usize>>;
            for (k, c) in self.chains.iter().enumerate() {
                let q = shift(&c.points);
                let target = c
                    .target
                    .map_or(v(self.points[*c.points.last().unwrap_or(&0)].at), v);
                let chain = world
                    .edit_stage(need(s.chains)?, |d, p| d.add(p, q, target))
                    .map_err(at(item("chains", k)))?;
                if let Some(o) = c.orbit {
                    l.orbits.push((chain, o));
                }
                chains = Some(chains.map_or(chain..chain + 1, |r| r.start..chain + 1));
            }
            built.chains = chains.unwrap_or(0..0);
            Ok(())
        })();
        // A body refused halfway leaves no points behind; the whole world is dropped with
        // the error anyway, so its stages need no undoing.
        if result.is_err() {
            l.world.truncate_points(mark);
        }
        result
    }
}

/// The signed area of the polygon `ring` (counter-clockwise positive), in m^2.
fn shoelace(ring: &[Vec2]) -> f32 {
    let n = ring.len();
    0.5 * (0..n)
        .map(|k| ring[k].perp(&ring[(k + 1) % n]))
        .sum::<f32>()
}
