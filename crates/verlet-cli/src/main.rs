//! `verlet`: runs a scene file (`verlet_world::file`) or the embedded default scene — a
//! rope, a cloth, blobs falling onto rocks before a wall, an arm reaching — and shows it as
//! an animated GIF, PNG frames or an SVG; checks a scene file; benches a scene.
//!
//! ```text
//! verlet run [SCENE] [--frames N] [--size WxH] [--out FILE.gif | FILE.png | FILE.svg | DIR/]
//! verlet check SCENE
//! verlet bench [SCENE] [--frames N]
//! ```
//!
//! `run` steps the scene at its frame length (the file's `run.dt`, 1/60 s unless told) for
//! its number of frames (`run.frames`, 240 unless told; `--frames` overrides), writes the
//! pictures asked for (a GIF of every second frame, the last frame as PNG or SVG, or every
//! frame as PNG into a directory), and prints a summary: frames, time per frame, the worst
//! stretch of a rigid link, area error of a blob and penetration of a point over the run,
//! and the chains' distance from their targets at the end. `check` reads and builds a file
//! and prints what it holds, or the error with its line and column. `bench` steps without
//! drawing, with the per-stage clock on, and prints the time per frame and per stage.

mod scene;

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use verlet_render::{Canvas, GifWriter, svg};
use verlet_world::StageStats;

use scene::{Measures, Show};

const USAGE: &str = "usage:
  verlet run [SCENE] [--frames N] [--size WxH] [--out FILE.gif | FILE.png | FILE.svg | DIR/]
  verlet check SCENE
  verlet bench [SCENE] [--frames N]";

/// The most frames one command steps: an hour at 60 Hz.
const MAX_FRAMES: u32 = 216_000;

/// What the command line asked for.
struct Args {
    command: String,
    /// The scene file; none for the default scene.
    scene: Option<PathBuf>,
    /// The frames to run; none for the scene's own number (`bench`: 600).
    frames: Option<u32>,
    size: (u32, u32),
    out: Option<PathBuf>,
}

fn parse(mut args: impl Iterator<Item = String>) -> Result<Args, String> {
    let command = args.next().ok_or("no command given")?;
    if !matches!(command.as_str(), "run" | "check" | "bench") {
        return Err(format!("unknown command {command:?}"));
    }
    let mut parsed = Args {
        command,
        scene: None,
        frames: None,
        size: (480, 270),
        out: None,
    };
    while let Some(flag) = args.next() {
        if !flag.starts_with("--") && parsed.scene.is_none() {
            parsed.scene = Some(PathBuf::from(flag));
            continue;
        }
        let mut value = || args.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--frames" if parsed.command != "check" => {
                let v = value()?;
                parsed.frames = Some(
                    v.parse()
                        .ok()
                        .filter(|&n| (1..=MAX_FRAMES).contains(&n))
                        .ok_or(format!("--frames takes 1 to {MAX_FRAMES}, got {v:?}"))?,
                );
            }
            "--size" if parsed.command == "run" => {
                let v = value()?;
                let side = |s: &str| s.parse::<u32>().ok().filter(|&n| (16..=4096).contains(&n));
                parsed.size = v
                    .split_once('x')
                    .and_then(|(w, h)| Some((side(w)?, side(h)?)))
                    .ok_or(format!("--size takes WxH, each 16 to 4096, got {v:?}"))?;
            }
            "--out" if parsed.command == "run" => parsed.out = Some(PathBuf::from(value()?)),
            _ => return Err(format!("unknown option {flag:?} for {}", parsed.command)),
        }
    }
    if parsed.command == "check" && parsed.scene.is_none() {
        return Err("check needs a scene file".into());
    }
    Ok(parsed)
}

/// The scene the command names, built.
fn load(args: &Args) -> Result<Show, String> {
    let shown = match &args.scene {
        Some(path) => Show::from_path(path),
        None => Show::default_scene(),
    };
    let name = args
        .scene
        .as_ref()
        .map_or("the default scene".to_string(), |p| p.display().to_string());
    shown.map_err(|e| format!("{name}: {e}"))
}

/// Where `run` writes its pictures.
enum Output {
    None,
    Gif(GifWriter<BufWriter<File>>),
    /// The last frame, as PNG or SVG.
    Last(PathBuf),
    /// Every frame as PNG, in this directory.
    Frames(PathBuf),
}

fn output(out: Option<&Path>, size: (u32, u32)) -> Result<Output, String> {
    let Some(path) = out else {
        return Ok(Output::None);
    };
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let dir = path.to_string_lossy().ends_with('/') || path.is_dir();
    match ext.as_deref() {
        _ if dir => {
            std::fs::create_dir_all(path).map_err(|e| format!("{}: {e}", path.display()))?;
            Ok(Output::Frames(path.to_path_buf()))
        }
        Some("gif") => {
            let file = File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
            let gif =
                GifWriter::new(BufWriter::new(file), size.0, size.1).map_err(|e| e.to_string())?;
            Ok(Output::Gif(gif))
        }
        Some("png" | "svg") => Ok(Output::Last(path.to_path_buf())),
        _ => Err(format!(
            "--out {}: give a .gif, .png or .svg file or a directory ending in /",
            path.display()
        )),
    }
}

fn run(args: &Args) -> Result<(), String> {
    // The scene is checked before any file is written.
    let mut demo = load(args)?;
    let (dt, frames) = (
        demo.loaded.run.dt,
        args.frames.unwrap_or(demo.loaded.run.frames),
    );
    let drawing = demo.drawing();
    let view = demo
        .view(args.size.0, args.size.1)
        .map_err(|e| e.to_string())?;
    let mut canvas = Canvas::new(view).map_err(|e| e.to_string())?;
    let mut out = output(args.out.as_deref(), args.size)?;
    let bar = ProgressBar::new(frames as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} frames, {elapsed} ({eta} left)")
            .map_err(|e| e.to_string())?,
    );
    let (mut physics, mut measures) = (Duration::ZERO, Measures::default());
    for frame in 0..frames {
        let clock = Instant::now();
        demo.step(dt).map_err(|e| e.to_string())?;
        physics += clock.elapsed();
        demo.measure(&mut measures).map_err(|e| e.to_string())?;
        let last = frame + 1 == frames;
        let draw = match &out {
            Output::None => false,
            Output::Gif(_) => frame % 2 == 1,
            Output::Last(_) => last,
            Output::Frames(_) => true,
        };
        if draw {
            canvas
                .draw(&demo.loaded.world, &drawing)
                .map_err(|e| e.to_string())?;
        }
        match &mut out {
            Output::Gif(gif) if draw => gif.frame(&canvas, 3).map_err(|e| e.to_string())?,
            Output::Frames(dir) => {
                let file = dir.join(format!("frame_{frame:05}.png"));
                let png = canvas.png().map_err(|e| e.to_string())?;
                std::fs::write(&file, png).map_err(|e| format!("{}: {e}", file.display()))?;
            }
            Output::Last(path) if last => {
                let bytes = if path
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("svg"))
                {
                    svg(&demo.loaded.world, &drawing, &view)
                        .map_err(|e| e.to_string())?
                        .into_bytes()
                } else {
                    canvas.png().map_err(|e| e.to_string())?
                };
                std::fs::write(&*path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
            }
            _ => {}
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    drop(out);
    let w = &demo.loaded.world;
    println!(
        "| frames | time per frame | worst stretch | area error | worst penetration | IK error |"
    );
    println!("|---|---|---|---|---|---|");
    println!(
        "| {} ({:.1} s) | {:.3} ms | {:.3} % | {:.3} % | {:.2} mm | {:.1} mm |",
        frames,
        frames as f32 * dt,
        physics.as_secs_f64() * 1e3 / frames as f64,
        measures.stretch * 100.0,
        measures.area_error * 100.0,
        measures.penetration.max(0.0) * 1e3,
        measures.ik_error * 1e3,
    );
    println!(
        "{} points, {} stages; the time is the physics' alone, drawing excluded",
        w.points().len(),
        w.stats().stages.len()
    );
    if let Some(path) = &args.out {
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn check(args: &Args) -> Result<(), String> {
    let demo = load(args)?;
    let scene = Show::scene(args.scene.as_deref()).map_err(|e| e.to_string())?;
    let l = &demo.loaded;
    let w = &l.world;
    let c = w.config();
    println!(
        "{}: a valid scene of {} points, {} bodies, {} planes and {} colliders",
        args.scene.as_deref().unwrap_or(Path::new("-")).display(),
        w.points().len(),
        l.bodies.len(),
        scene.planes.len(),
        scene.colliders.len(),
    );
    println!(
        "world: gravity ({}, {}) m/s^2, {} substeps x {} iterations, {:?} projection, sleeping {}",
        c.gravity.x,
        c.gravity.y,
        c.substeps,
        c.iterations,
        scene.world.projection,
        if c.sleep.is_some() { "on" } else { "off" },
    );
    println!(
        "run: {} frames of {:.4} s ({:.1} s)",
        l.run.frames,
        l.run.dt,
        l.run.frames as f32 * l.run.dt
    );
    println!("| # | body | points | links |");
    println!("|---|---|---|---|");
    for (k, b) in l.bodies.iter().enumerate() {
        println!(
            "| {k} | {} | {} | {} |",
            b.kind,
            b.points.len(),
            b.links.len()
        );
    }
    println!(
        "stages, in run order: {}",
        w.stats()
            .stages
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

fn bench(args: &Args) -> Result<(), String> {
    let mut demo = load(args)?;
    let (dt, frames) = (demo.loaded.run.dt, args.frames.unwrap_or(600));
    demo.loaded.world.set_profiling(true);
    let mut stages: Vec<(String, Duration)> = Vec::new();
    let clock = Instant::now();
    for _ in 0..frames {
        demo.step(dt).map_err(|e| e.to_string())?;
        let stats: &[StageStats] = &demo.loaded.world.stats().stages;
        if stages.is_empty() {
            stages = stats
                .iter()
                .map(|s| (s.name.clone(), Duration::ZERO))
                .collect();
        }
        for (total, s) in stages.iter_mut().zip(stats) {
            total.1 += s.time;
        }
    }
    let c = demo.loaded.world.config();
    println!(
        "{frames} frames of {}, {} points, {} x {} at {:.0} Hz, profiling on",
        args.scene
            .as_ref()
            .map_or("the default scene".into(), |p| p.display().to_string()),
        demo.loaded.world.points().len(),
        c.substeps,
        c.iterations,
        1.0 / dt,
    );
    let frames = frames as f64;
    println!("| stage | time per frame |");
    println!("|---|---|");
    for (name, total) in &stages {
        println!("| {name} | {:.3} ms |", total.as_secs_f64() * 1e3 / frames);
    }
    println!(
        "| the whole step | {:.3} ms |",
        clock.elapsed().as_secs_f64() * 1e3 / frames
    );
    Ok(())
}

fn main() -> ExitCode {
    let args = match parse(std::env::args().skip(1)) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("verlet: {e}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let done = match args.command.as_str() {
        "run" => run(&args),
        "check" => check(&args),
        _ => bench(&args),
    };
    match done {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("verlet: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(line: &str) -> Result<Args, String> {
        parse(line.split_whitespace().map(String::from))
    }

    #[test]
    fn the_command_line_is_read_and_bad_ones_are_refused() {
        let a = args("run --frames 30 --size 320x180 --out x.gif").unwrap();
        assert_eq!((a.frames, a.size), (Some(30), (320, 180)));
        assert_eq!(a.out, Some(PathBuf::from("x.gif")));
        assert_eq!(a.scene, None);
        let a = args("run pile.json --frames 30").unwrap();
        assert_eq!(a.scene, Some(PathBuf::from("pile.json")));
        assert_eq!(args("bench").unwrap().frames, None);
        assert!(args("check a.json").is_ok());
        for bad in [
            "",
            "fly",
            "check",
            "check a.json --frames 3",
            "run a.json b.json",
            "run --frames 0",
            "run --frames 1e12",
            "run --frames",
            "run --size 10x10",
            "run --size 320",
            "bench --out x.gif",
            "run --colour red",
        ] {
            assert!(args(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn the_default_scene_runs_and_holds_together() {
        let mut demo = Show::default_scene().unwrap();
        let mut m = Measures::default();
        for _ in 0..120 {
            demo.step(1.0 / 60.0).unwrap();
            demo.measure(&mut m).unwrap();
        }
        assert!(m.stretch < 0.05, "{m:?}");
        assert!(m.area_error < 0.05, "{m:?}");
        assert!(m.penetration < 0.02, "{m:?}");
        assert!(m.ik_error < 0.3, "{m:?}");
    }
}
