//! A scene loaded for the command: its world, what a picture of it shows, and what the
//! summary measures. Without a file it is the embedded default scene
//! (`examples/scenes/default.json`): a rope swinging from a pin, a cloth hung from its top
//! row, blobs dropped onto rocks and the ground before a wall, and an arm reaching for a
//! target that circles.

use std::path::Path;

use verlet_core::math::{Vec2, vec2};
use verlet_render::{Drawing, View};
use verlet_world::WorldError;
use verlet_world::file::{self, Limits, Loaded, Scene, SceneError};

/// The scene `verlet run` shows when given none.
pub const DEFAULT: &str = include_str!("../../../examples/scenes/default.json");

/// A scene, built and ready to step.
pub struct Show {
    /// The scene as built.
    pub loaded: Loaded,
}

/// What the summary table reports, each the worst over the run so far.
#[derive(Debug, Clone, Copy, Default)]
pub struct Measures {
    /// The largest strain of any rigid link (ropes', cloths', arms'; a blob's skin is
    /// compliant), `|length - rest| / rest`.
    pub stretch: f32,
    /// The largest relative area error of any blob.
    pub area_error: f32,
    /// The deepest any point went into a plane or a collider, in m.
    pub penetration: f32,
    /// The largest distance of a chain's tip from its target, in m (the last frame's).
    pub ik_error: f32,
}

impl Show {
    /// The default scene.
    pub fn default_scene() -> Result<Show, SceneError> {
        Show::from_text(DEFAULT)
    }

    /// The scene in the file at `path`, within the default [`Limits`].
    pub fn from_path(path: &Path) -> Result<Show, SceneError> {
        let text = file::read_path(path, &Limits::default())?;
        Show::from_text(&text)
    }

    fn from_text(text: &str) -> Result<Show, SceneError> {
        let mut loaded = file::load_str(text, &Limits::default())?;
        loaded.world.set_profiling(false);
        Ok(Show { loaded })
    }

    /// The scene as a description, read back from `path` or the default scene's text.
    pub fn scene(path: Option<&Path>) -> Result<Scene, SceneError> {
        let limits = Limits::default();
        match path {
            Some(p) => Scene::from_json(&file::read_path(p, &limits)?, &limits),
            None => Scene::from_json(DEFAULT, &limits),
        }
    }

    /// What a picture of the scene shows.
    pub fn drawing(&self) -> Drawing {
        let s = &self.loaded.stages;
        Drawing {
            links: s.links.into_iter().collect(),
            limits: s.limits.into_iter().collect(),
            rods: s.rods.into_iter().collect(),
            areas: s.areas.into_iter().collect(),
            balloons: s.balloons.into_iter().collect(),
            planes: s.planes.into_iter().collect(),
            colliders: s.colliders.into_iter().collect(),
            chains: s.chains.into_iter().collect(),
            points: true,
        }
    }

    /// The view of the scene at `width` x `height` pixels: the file's, or the box around
    /// every point, plane point and collider, with a margin.
    pub fn view(&self, width: u32, height: u32) -> Result<View, verlet_render::RenderError> {
        if let Some([a, b]) = self.loaded.run.view {
            return View::fit(width, height, vec2(a[0], a[1]), vec2(b[0], b[1]));
        }
        let w = &self.loaded.world;
        let mut lo = Vec2::repeat(f32::INFINITY);
        let mut hi = Vec2::repeat(f32::NEG_INFINITY);
        let mut take = |p: Vec2| {
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        };
        let p = w.points();
        (0..p.len())
            .filter_map(|i| p.position(i))
            .for_each(&mut take);
        if let Some(planes) = self.loaded.stages.planes.and_then(|h| w.stage(h).ok()) {
            (0..planes.len())
                .filter_map(|k| planes.plane(k))
                .for_each(|pl| take(pl.normal() * pl.offset()));
        }
        if let Some(c) = self.loaded.stages.colliders.and_then(|h| w.stage(h).ok()) {
            for k in 0..c.len() {
                if let Some(col) = c.collider(k) {
                    let aabb = col.shape().compute_aabb(col.pose());
                    take(aabb.mins.coords);
                    take(aabb.maxs.coords);
                }
            }
        }
        if !(lo.x <= hi.x && lo.y <= hi.y) {
            (lo, hi) = (vec2(-1.0, -1.0), vec2(1.0, 1.0));
        }
        let margin = Vec2::repeat(0.1 * (hi - lo).max() + 0.2);
        View::fit(width, height, lo - margin, hi + margin)
    }

    /// Steps one frame of `dt` s (moving the targets that circle first).
    pub fn step(&mut self, dt: f32) -> Result<(), WorldError> {
        self.loaded.step(dt)
    }

    /// Takes the worst of `m` and the scene now.
    pub fn measure(&self, m: &mut Measures) -> Result<(), WorldError> {
        let l = &self.loaded;
        let w = &l.world;
        let p = w.points();
        if let Some(links) = l.stages.links {
            let links = w.stage(links)?;
            for k in l
                .bodies
                .iter()
                .filter(|b| b.rigid)
                .flat_map(|b| b.links.clone())
            {
                if let (Some(len), Some(rest)) = (links.length(p, k), links.rest_length(k))
                    && rest > 0.0
                {
                    m.stretch = m.stretch.max((len - rest).abs() / rest);
                }
            }
        }
        if let Some(areas) = l.stages.areas {
            let areas = w.stage(areas)?;
            for k in l.bodies.iter().filter_map(|b| b.area) {
                if let (Some(a), Some(t)) = (areas.area(p, k), areas.target_area(k)) {
                    m.area_error = m.area_error.max((a - t).abs() / t);
                }
            }
        }
        let planes = l.stages.planes.map(|h| w.stage(h)).transpose()?;
        let rocks = l.stages.colliders.map(|h| w.stage(h)).transpose()?;
        for i in 0..p.len() {
            let (at, r) = (
                p.position(i).unwrap_or_default(),
                p.radius(i).unwrap_or(0.0),
            );
            if let Some(planes) = planes {
                for k in 0..planes.len() {
                    if let Some(pl) = planes.plane(k) {
                        m.penetration = m.penetration.max(r - pl.signed_distance(at));
                    }
                }
            }
            if let Some(rocks) = rocks {
                m.penetration = m.penetration.max(rocks.penetration(at, r));
            }
        }
        if let Some(chains) = l.stages.chains {
            let chains = w.stage(chains)?;
            m.ik_error = 0.0;
            for k in 0..chains.len() {
                m.ik_error = m.ik_error.max(chains.tip_error(p, k).unwrap_or(0.0));
            }
        }
        Ok(())
    }
}
