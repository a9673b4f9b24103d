//! Scene files: every example scene loads and steps, a scene round-trips through its text,
//! and each malformed or hostile file gets its error, with where it is.

use std::path::PathBuf;

use verlet_world::file::{self, Limits, Scene, SceneError};

use crate::snapshot::bits;

fn scenes() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/scenes");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    assert!(files.len() >= 4, "the example scenes: {files:?}");
    files
}

#[test]
fn every_example_scene_loads_and_steps_without_blowing_up() {
    for path in scenes() {
        let mut loaded = file::load_path(&path, &Limits::default())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let dt = loaded.run.dt;
        for _ in 0..120 {
            loaded.step(dt).unwrap();
        }
        let w = &loaded.world;
        let p = w.points();
        let worst = (0..p.len())
            .map(|i| p.position(i).unwrap().norm())
            .fold(0.0f32, f32::max);
        assert!(
            worst.is_finite() && worst < 20.0,
            "{}: a point is {worst} m out",
            path.display()
        );
        println!(
            "{}: {} points, {} bodies",
            path.display(),
            p.len(),
            loaded.bodies.len()
        );
    }
}

#[test]
fn the_readmes_scene_loads_and_steps() {
    let readme = include_str!("../README.md");
    let blocks: Vec<&str> = readme
        .split("```json\n")
        .skip(1)
        .map(|b| b.split("```").next().unwrap())
        .collect();
    assert!(!blocks.is_empty(), "the README shows a scene");
    for text in blocks {
        let mut loaded = file::load_str(text, &Limits::default()).unwrap_or_else(|e| panic!("{e}"));
        for _ in 0..60 {
            loaded.step(loaded.run.dt).unwrap();
        }
    }
}

#[test]
fn a_scene_round_trips_through_its_text_to_the_same_world() {
    for path in scenes() {
        let text = std::fs::read_to_string(&path).unwrap();
        let limits = Limits::default();
        let first = Scene::from_json(&text, &limits).unwrap();
        let written = first.to_json();
        let second = Scene::from_json(&written, &limits).unwrap();
        assert_eq!(first, second, "{}", path.display());
        assert_eq!(
            written,
            second.to_json(),
            "{}: the text is stable",
            path.display()
        );
        let (mut a, mut b) = (
            first.build(&limits).unwrap(),
            second.build(&limits).unwrap(),
        );
        assert_eq!(bits(&a.world), bits(&b.world), "{}", path.display());
        for _ in 0..60 {
            a.step(a.run.dt).unwrap();
            b.step(b.run.dt).unwrap();
        }
        assert_eq!(bits(&a.world), bits(&b.world), "{}", path.display());
    }
}

/// The error a text gets, with its line and column.
fn refused(text: &str, limits: &Limits) -> (SceneError, (usize, usize)) {
    let e = file::load_str(text, limits).expect_err(text);
    let at = e
        .line_column()
        .unwrap_or_else(|| panic!("{e} says where it is"));
    (e, at)
}

#[test]
fn a_bad_file_gets_an_error_with_its_line_column_and_what_is_wrong() {
    let limits = Limits::default();
    let cases: &[(&str, (usize, usize), &str)] = &[
        // Not JSON.
        (
            "{\n  \"bodies\": [\n    { \"rope\": { } },\n  ]\n}",
            (4, 3),
            "trailing comma",
        ),
        // A field the format does not know: a typo is never ignored.
        (
            "{\n  \"bodies\": [\n    { \"rope\": { \"segmnts\": 10 } }\n  ]\n}",
            (3, 25),
            "unknown field `segmnts`",
        ),
        // A value of the wrong type.
        (
            "{ \"world\": { \"substeps\": \"eight\" } }",
            (1, 32),
            "invalid type",
        ),
        (
            "{ \"world\": { \"substeps\": -8 } }",
            (1, 27),
            "invalid value",
        ),
        // JSON has no NaN.
        (
            "{ \"world\": {\n \"damping\": NaN } }",
            (2, 13),
            "expected value",
        ),
        // A body kind that does not exist.
        (
            "{ \"bodies\": [ { \"rop\": {} } ] }",
            (1, 21),
            "unknown variant `rop`",
        ),
        // An index past the body's points, located at the item that holds it.
        (
            "{ \"bodies\": [ { \"points\": {\n  \"points\": [ {}, {} ],\n  \"links\": [ { \"points\": [0, 1] }, { \"points\": [1, 7] } ] } } ] }",
            (3, 36),
            "point 7 is out of range: the body has 2 points",
        ),
        // A link of three points.
        (
            "{ \"bodies\": [ { \"points\": { \"points\": [ {}, {}, {} ],\n \"links\": [ { \"points\": [0, 1, 2] } ] } } ] }",
            (2, 13),
            "takes 2 points, got 3",
        ),
        // 1e39 overflows f32: infinite, which the builder refuses.
        (
            "{ \"bodies\": [\n  { \"rope\": {} },\n  { \"rope\": { \"start\": [1e39, 0] } } ] }",
            (3, 3),
            "rope start",
        ),
        // A collider shape with no size.
        (
            "{ \"colliders\": [ { \"shape\": { \"ball\": { \"radius\": 0 } } } ] }",
            (1, 29),
            "is not a shape",
        ),
        // Kinetic friction above static.
        (
            "{ \"planes\": [ {}, { \"material\": { \"friction\": [0.2, 0.5] } } ] }",
            (1, 19),
            "kinetic",
        ),
        // Settings the world refuses.
        ("{ \"world\": { \"substeps\": 0 } }", (1, 12), "substeps"),
        ("{ \"run\": { \"dt\": 0 } }", (1, 18), "not > 0"),
    ];
    for &(text, at, what) in cases {
        let (e, found) = refused(text, &limits);
        let message = e.to_string();
        assert_eq!(found, at, "{text}\n{message}");
        assert!(message.contains(what), "{text}\n{message}");
        assert!(
            message.starts_with(&format!("line {}, column {}", at.0, at.1)),
            "{message}"
        );
    }
}

#[test]
fn a_hostile_file_is_refused_before_anything_is_built_for_it() {
    let limits = Limits::default();
    // A generator asking for 10^12 points, and one whose size overflows when multiplied.
    for (text, what) in [
        (
            "{ \"bodies\": [ { \"rope\": {} },\n { \"rope\": { \"segments\": 1000000000000 } } ] }",
            "points",
        ),
        (
            "{ \"bodies\": [\n { \"cloth\": { \"columns\": 18446744073709551615, \"rows\": 18446744073709551615 } } ] }",
            "points",
        ),
    ] {
        let (e, at) = refused(text, &limits);
        assert!(
            matches!(e, SceneError::Limit { what: w, .. } if w == what),
            "{e}"
        );
        assert_eq!(at.0, 2, "{e}");
        println!("{e}");
    }
    // Bodies each within the limit whose sum is not.
    let many = format!(
        "{{ \"bodies\": [ {} ] }}",
        ["{ \"cloth\": { \"columns\": 1000, \"rows\": 300 } }"; 4].join(", ")
    );
    let (e, _) = refused(&many, &limits);
    assert!(
        matches!(&e, SceneError::Limit { path, requested: 1_200_000, .. } if path == "bodies[3]"),
        "{e}"
    );
    // The limits can be raised, and lowered.
    let small = Limits {
        max_points: 100,
        ..Limits::default()
    };
    let (e, _) = refused(
        "{ \"bodies\": [ { \"rope\": { \"segments\": 100 } } ] }",
        &small,
    );
    assert!(matches!(e, SceneError::Limit { limit: 100, .. }), "{e}");
    assert!(
        file::load_str(
            "{ \"bodies\": [ { \"rope\": { \"segments\": 99 } } ] }",
            &small
        )
        .is_ok()
    );
    // A text longer than the limit is refused before it is parsed.
    let tight = Limits {
        max_bytes: 1 << 10,
        ..Limits::default()
    };
    let long = format!("{{ \"bodies\": [], \"x\": \"{}\" }}", "a".repeat(2 << 10));
    assert!(matches!(
        Scene::from_json(&long, &tight),
        Err(SceneError::TooLarge { limit: 1024, .. })
    ));
}

#[test]
fn a_file_past_the_size_limit_is_refused_unread() {
    // A gigabyte file (sparse: nothing is written to disk) is refused from its size.
    let dir = std::env::temp_dir().join(format!("verlet-files-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("huge.json");
    let f = std::fs::File::create(&path).unwrap();
    f.set_len(1 << 30).unwrap();
    let e = file::load_path(&path, &Limits::default()).unwrap_err();
    assert!(
        matches!(e, SceneError::TooLarge { bytes, .. } if bytes == 1 << 30),
        "{e}"
    );
    let missing = file::load_path(dir.join("missing.json"), &Limits::default()).unwrap_err();
    assert!(matches!(missing, SceneError::Io { .. }), "{missing}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_scene_built_from_a_file_matches_the_same_scene_built_in_code() {
    use verlet::constraints::Projection;
    use verlet::prelude::*;
    let text = r#"{ "bodies": [
        { "rope": { "start": [0, 2], "end": [2, 2], "segments": 20 } },
        { "blob": { "centre": [3, 1], "radius": 0.3, "points": 24 } } ],
        "planes": [ {} ] }"#;
    let mut loaded = file::load_str(text, &Limits::default()).unwrap();
    let mut w = World::new(WorldConfig::default()).unwrap();
    let links = w
        .add_stage(DistanceConstraints::new(Projection::Xpbd))
        .unwrap();
    let areas = w.add_stage(AreaConstraints::new(Projection::Xpbd)).unwrap();
    let planes = w.add_stage(Planes::new()).unwrap();
    scene::rope(
        &mut w,
        links,
        &RopeSpec::new(vec2(0.0, 2.0), vec2(2.0, 2.0), 20),
    )
    .unwrap();
    scene::blob(
        &mut w,
        links,
        areas,
        &BlobSpec::new(vec2(3.0, 1.0), 0.3, 24),
    )
    .unwrap();
    w.edit_stage(planes, |p, _| {
        Ok::<_, WorldError>(p.add(Plane::ground(0.0)?, Material::default()))
    })
    .unwrap();
    for _ in 0..90 {
        loaded.step(1.0 / 60.0).unwrap();
        w.step(1.0 / 60.0).unwrap();
    }
    assert_eq!(bits(&loaded.world), bits(&w));
}

#[test]
fn a_scenes_sleep_takes_its_jitter_and_defaults_the_rest() {
    let world = |sleep: &str| {
        let text = format!(r#"{{ "world": {{ "sleep": {sleep} }} }}"#);
        file::load_str(&text, &Limits::default()).map(|l| l.world.config().sleep)
    };
    assert_eq!(world("{}").unwrap(), Some(verlet::Sleep::default()));
    let still = world(r#"{ "jitter": 0.002 }"#).unwrap().unwrap();
    assert_eq!(still.jitter, 0.002);
    assert_eq!((still.speed, still.time), (0.01, 0.5));
    assert!(matches!(
        world(r#"{ "jitter": -1 }"#),
        Err(SceneError::Invalid { .. })
    ));
}
