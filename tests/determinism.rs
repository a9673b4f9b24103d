//! Determinism: a fixed mixed scene hashes to a pinned value after a fixed number of
//! frames, the same at 1, 2 and 3 threads, as Box2D's determinism test does. A change that
//! moves any bit of any point fails it; one that means to (a new solver default) repins
//! the value the failure prints.

use verlet::collide::parry::shape::SharedShape;
use verlet::collide::{Collider, Colliders};
use verlet::math::Isometry2;
use verlet::prelude::*;

/// FNV-1a over the bits of every position and velocity.
fn hash(w: &World) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for i in 0..w.points().len() {
        let (p, v) = (
            w.points().position(i).unwrap(),
            w.points().velocity(i).unwrap(),
        );
        for x in [p.x, p.y, v.x, v.y] {
            for b in x.to_bits().to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

/// A curtain of 256 x 128 points (enough that the step and its stages split across
/// threads), a rope draped over a ball, four blobs falling on the ground and an arm
/// reaching for a target that circles.
fn mixed_scene(threads: u32) -> (World, StageHandle<IkChains>, usize) {
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.set_threads(threads).unwrap();
    let layers = Layers::add(&mut w, Projection::Xpbd).unwrap();
    layers
        .add_ground(&mut w, -3.0, Material::default())
        .unwrap();
    let mut colliders = Colliders::new();
    let ball = Isometry2::translation(9.5, 2.5);
    colliders.add(Collider::new(SharedShape::ball(0.6), ball).unwrap());
    w.add_stage(colliders).unwrap();

    scene::cloth(
        &mut w,
        layers.links,
        &ClothSpec::new(vec2(-13.0, 4.0), 256, 128),
    )
    .unwrap();
    let rope = RopeSpec {
        radius: 0.02,
        pin_start: false,
        ..RopeSpec::new(vec2(8.0, 3.5), vec2(11.0, 3.5), 30)
    };
    scene::rope(&mut w, layers.links, &rope).unwrap();
    for k in 0..4 {
        let blob = BlobSpec {
            point_radius: 0.02,
            ..BlobSpec::new(vec2(1.0 + 1.2 * k as f32, -1.0 + 0.3 * k as f32), 0.4, 24)
        };
        scene::blob(&mut w, layers.links, layers.areas, &blob).unwrap();
    }
    let arm = ArmSpec {
        target: vec2(-15.0, -1.0),
        ..ArmSpec::new(vec2(-16.0, -2.5), 5, 0.4)
    };
    let arm = scene::arm(&mut w, layers.links, layers.chains, &arm).unwrap();
    (w, layers.chains, arm.chain)
}

fn run(threads: u32, frames: u32) -> u64 {
    let (mut w, chains, arm) = mixed_scene(threads);
    for frame in 0..frames {
        let a = frame as f32 * 0.05;
        let target = vec2(-16.0 + 1.2 * a.cos(), -2.5 + 1.2 * a.sin().abs());
        w.edit_stage(chains, |c, _| c.set_target(arm, target))
            .unwrap();
        w.step(1.0 / 60.0).unwrap();
    }
    hash(&w)
}

/// The hash of the mixed scene after [`FRAMES`] frames. It holds on x86-64 with the
/// platform's `libm` as CI has it; the thread-count equality below holds anywhere.
const PINNED: u64 = 0x9dd9_0a80_0425_89df;
const FRAMES: u32 = 60;

#[test]
fn a_mixed_scene_hashes_to_its_pinned_value_at_every_thread_count() {
    let hashes: Vec<u64> = [1, 2, 3].iter().map(|&t| run(t, FRAMES)).collect();
    assert!(
        hashes.iter().all(|&h| h == hashes[0]),
        "threads 1, 2, 3 gave {hashes:x?}"
    );
    assert_eq!(hashes[0], PINNED, "the pinned hash: {:#018x}", hashes[0]);
}
