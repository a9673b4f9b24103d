//! The scene `verlet run` shows when given none: a rope swinging from a pin, a cloth hung
//! from its top row, blobs dropped onto rocks and the ground before a wall, and an arm
//! reaching for a target that circles.

use verlet_collide::parry::shape::SharedShape;
use verlet_collide::{Collider, Colliders, Material};
use verlet_constraints::Projection;
use verlet_core::math::{Isometry2, Vec2, vec2};
use verlet_render::{Drawing, View};
use verlet_world::scene::{self, ArmSpec, BlobSpec, ClothSpec, Layers, RopeSpec};
use verlet_world::{StageHandle, World, WorldConfig, WorldError};

/// The default scene, built and ready to step.
pub struct Demo {
    /// The world.
    pub world: World,
    layers: Layers,
    colliders: StageHandle<Colliders>,
    blobs: Vec<scene::Blob>,
    arm: scene::Arm,
    /// The links of the rope, the cloth and the arm: rigid ones, whose stretch is error.
    rigid: Vec<std::ops::Range<usize>>,
    /// The arm target's circle: its centre and radius, in m.
    circle: (Vec2, f32),
}

/// What the summary table reports, each the worst over the run so far.
#[derive(Debug, Clone, Copy, Default)]
pub struct Measures {
    /// The largest strain of any rigid link (the rope's, the cloth's, the arm's; a blob's
    /// skin is compliant), `|length - rest| / rest`.
    pub stretch: f32,
    /// The largest relative area error of any blob.
    pub area_error: f32,
    /// The deepest any point went into the ground or a rock, in m.
    pub penetration: f32,
    /// The arm's tip's distance from its target, in m (the last frame's).
    pub ik_error: f32,
}

impl Demo {
    /// Builds the scene at the default settings (8 substeps x 2 iterations).
    pub fn new() -> Result<Demo, WorldError> {
        let mut world = World::new(WorldConfig {
            damping: verlet_core::Damping::from_rate(0.2)?,
            ..WorldConfig::default()
        })?;
        world.set_profiling(false);
        let layers = Layers::add(&mut world, Projection::Xpbd)?;
        let ground = Material::new(0.2)?.with_friction(0.6, 0.5)?;
        layers.add_ground(&mut world, 0.0, ground)?;
        // A wall at the right edge of the picture, so nothing rolls out of it.
        let wall = verlet_collide::Plane::new(vec2(-1.0, 0.0), vec2(3.9, 0.0))?;
        world.edit_stage(layers.planes, |p, _| {
            Ok::<_, WorldError>(p.add(wall, ground))
        })?;
        let colliders = world.add_stage(Colliders::new())?;
        world.edit_stage(colliders, |c, _| {
            let rock = |shape, x: f32, y: f32, angle: f32| {
                Collider::new(shape, Isometry2::new(vec2(x, y), angle))
                    .map(|c| c.with_material(ground))
            };
            c.add(rock(SharedShape::ball(0.35), 0.6, 0.0, 0.0)?);
            c.add(rock(SharedShape::cuboid(0.5, 0.25), 2.2, 0.15, 0.35)?);
            Ok::<_, WorldError>(())
        })?;
        // A rope swinging from a pin, released horizontal.
        let rope = scene::rope(
            &mut world,
            layers.links,
            &RopeSpec::new(vec2(-3.6, 3.4), vec2(-1.8, 3.4), 24),
        )?;
        // A cloth hung from its top row.
        let cloth = ClothSpec {
            spacing: 0.08,
            point_mass: 0.02,
            ..ClothSpec::new(vec2(-1.2, 3.6), 14, 12)
        };
        let cloth = scene::cloth(&mut world, layers.links, &cloth)?;
        // Blobs dropped onto the rocks and the ground, touching each other.
        let jelly = Material::new(0.1)?.with_friction(0.5, 0.4)?;
        let mut blobs = Vec::new();
        for (x, y) in [(1.35, 0.9), (1.3, 1.6), (1.5, 2.3), (2.6, 1.6)] {
            let spec = BlobSpec {
                point_radius: 0.02,
                ..BlobSpec::new(vec2(x, y), 0.3, 24)
            };
            blobs.push(layers.add_blob_body(&mut world, &spec, jelly)?);
        }
        // An arm rising from the ground, reaching for a target that circles.
        let circle = (vec2(-2.6, 1.5), 0.6);
        let arm = ArmSpec {
            direction: vec2(0.0, 1.0),
            target: circle.0 + vec2(circle.1, 0.0),
            ..ArmSpec::new(vec2(-2.6, 0.0), 8, 0.22)
        };
        let arm = scene::arm(&mut world, layers.links, layers.chains, &arm)?;
        let rigid = vec![rope.links, cloth.links, arm.links.clone()];
        Ok(Demo {
            rigid,
            world,
            layers,
            colliders,
            blobs,
            arm,
            circle,
        })
    }

    /// What a picture of the scene shows, and the view that fits it.
    pub fn drawing(&self) -> Drawing {
        Drawing {
            colliders: vec![self.colliders],
            ..Drawing::layers(&self.layers)
        }
    }

    /// The view of the scene at `width` x `height` pixels.
    pub fn view(width: u32, height: u32) -> Result<View, verlet_render::RenderError> {
        View::fit(width, height, vec2(-5.6, -0.4), vec2(4.0, 4.0))
    }

    /// Moves the arm's target to where it is at `time` s, then steps one frame of `dt` s.
    pub fn step(&mut self, time: f32, dt: f32) -> Result<(), WorldError> {
        let (centre, radius) = self.circle;
        let a = 1.5 * time;
        let target = centre + vec2(a.cos(), a.sin()) * radius;
        let chain = self.arm.chain;
        self.world
            .edit_stage(self.layers.chains, |c, _| c.set_target(chain, target))?;
        self.world.step(dt)
    }

    /// Takes the worst of `m` and the scene now.
    pub fn measure(&self, m: &mut Measures) -> Result<(), WorldError> {
        let w = &self.world;
        let p = w.points();
        let links = w.stage(self.layers.links)?;
        for k in self.rigid.iter().flat_map(|r| r.clone()) {
            if let (Some(len), Some(rest)) = (links.length(p, k), links.rest_length(k))
                && rest > 0.0
            {
                m.stretch = m.stretch.max((len - rest).abs() / rest);
            }
        }
        let areas = w.stage(self.layers.areas)?;
        for b in &self.blobs {
            if let (Some(a), Some(t)) = (areas.area(p, b.area), areas.target_area(b.area)) {
                m.area_error = m.area_error.max((a - t).abs() / t);
            }
        }
        let rocks = w.stage(self.colliders)?;
        for i in 0..p.len() {
            let (at, r) = (
                p.position(i).unwrap_or_default(),
                p.radius(i).unwrap_or(0.0),
            );
            let into_ground = r - at.y;
            m.penetration = m.penetration.max(into_ground).max(rocks.penetration(at, r));
        }
        let chains = w.stage(self.layers.chains)?;
        let tip = p.position(self.arm.points.end - 1).unwrap_or_default();
        m.ik_error = chains
            .target(self.arm.chain)
            .map_or(0.0, |t| (t - tip).norm());
        Ok(())
    }
}
