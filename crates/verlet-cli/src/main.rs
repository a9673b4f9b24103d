//! `verlet`: runs the default scene — a rope, a cloth, blobs falling onto rocks before a
//! wall, an arm reaching — and shows it as an animated GIF, PNG frames or an SVG, or
//! benches it.
//!
//! ```text
//! verlet run [--frames N] [--size WxH] [--out FILE.gif | FILE.png | FILE.svg | DIR/]
//! verlet bench [--frames N]
//! ```
//!
//! `run` steps the scene at 60 Hz (240 frames unless told), writes the pictures asked for
//! (a GIF of every second frame, the last frame as PNG or SVG, or every frame as PNG into a
//! directory), and prints a summary: frames, time per frame, the worst stretch of a link,
//! area error of a blob and penetration of a point over the run, and the arm's distance
//! from its target at the end. `bench` steps without drawing, with the per-stage clock on,
//! and prints the time per frame and per stage.

mod scene;

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use verlet_render::{Canvas, GifWriter, svg};
use verlet_world::StageStats;

use scene::{Demo, Measures};

const USAGE: &str = "usage:
  verlet run [--frames N] [--size WxH] [--out FILE.gif | FILE.png | FILE.svg | DIR/]
  verlet bench [--frames N]";

/// The most frames one command steps: an hour at 60 Hz.
const MAX_FRAMES: u32 = 216_000;

const DT: f32 = 1.0 / 60.0;

/// What the command line asked for.
struct Args {
    command: String,
    frames: u32,
    size: (u32, u32),
    out: Option<PathBuf>,
}

fn parse(mut args: impl Iterator<Item = String>) -> Result<Args, String> {
    let command = args.next().ok_or("no command given")?;
    if command != "run" && command != "bench" {
        return Err(format!("unknown command {command:?}"));
    }
    let mut parsed = Args {
        frames: if command == "run" { 240 } else { 600 },
        command,
        size: (480, 270),
        out: None,
    };
    while let Some(flag) = args.next() {
        let mut value = || args.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--frames" => {
                let v = value()?;
                parsed.frames = v
                    .parse()
                    .ok()
                    .filter(|&n| (1..=MAX_FRAMES).contains(&n))
                    .ok_or(format!("--frames takes 1 to {MAX_FRAMES}, got {v:?}"))?;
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
    Ok(parsed)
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
    let mut demo = Demo::new().map_err(|e| e.to_string())?;
    let drawing = demo.drawing();
    let view = Demo::view(args.size.0, args.size.1).map_err(|e| e.to_string())?;
    let mut canvas = Canvas::new(view).map_err(|e| e.to_string())?;
    let mut out = output(args.out.as_deref(), args.size)?;
    let bar = ProgressBar::new(args.frames as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} frames, {elapsed} ({eta} left)")
            .map_err(|e| e.to_string())?,
    );
    let (mut physics, mut measures) = (Duration::ZERO, Measures::default());
    for frame in 0..args.frames {
        let clock = Instant::now();
        demo.step(frame as f32 * DT, DT)
            .map_err(|e| e.to_string())?;
        physics += clock.elapsed();
        demo.measure(&mut measures).map_err(|e| e.to_string())?;
        let last = frame + 1 == args.frames;
        let draw = match &out {
            Output::None => false,
            Output::Gif(_) => frame % 2 == 1,
            Output::Last(_) => last,
            Output::Frames(_) => true,
        };
        if draw {
            canvas
                .draw(&demo.world, &drawing)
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
                    svg(&demo.world, &drawing, &view)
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
    let w = &demo.world;
    println!(
        "| frames | time per frame | worst stretch | area error | worst penetration | IK error |"
    );
    println!("|---|---|---|---|---|---|");
    println!(
        "| {} ({:.1} s) | {:.3} ms | {:.3} % | {:.3} % | {:.2} mm | {:.1} mm |",
        args.frames,
        args.frames as f32 * DT,
        physics.as_secs_f64() * 1e3 / args.frames as f64,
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

fn bench(args: &Args) -> Result<(), String> {
    let mut demo = Demo::new().map_err(|e| e.to_string())?;
    demo.world.set_profiling(true);
    let mut stages: Vec<(String, Duration)> = Vec::new();
    let clock = Instant::now();
    for frame in 0..args.frames {
        demo.step(frame as f32 * DT, DT)
            .map_err(|e| e.to_string())?;
        let stats: &[StageStats] = &demo.world.stats().stages;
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
    let frames = args.frames as f64;
    println!(
        "{} frames of the default scene, {} points, 8 x 2 at 60 Hz, profiling on",
        args.frames,
        demo.world.points().len()
    );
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
    let done = if args.command == "run" {
        run(&args)
    } else {
        bench(&args)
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
        assert_eq!((a.frames, a.size), (30, (320, 180)));
        assert_eq!(a.out, Some(PathBuf::from("x.gif")));
        assert_eq!(args("bench").unwrap().frames, 600);
        for bad in [
            "",
            "fly",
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
        let mut demo = Demo::new().unwrap();
        let mut m = Measures::default();
        for frame in 0..120 {
            demo.step(frame as f32 * DT, DT).unwrap();
            demo.measure(&mut m).unwrap();
        }
        assert!(m.stretch < 0.05, "{m:?}");
        assert!(m.area_error < 0.05, "{m:?}");
        assert!(m.penetration < 0.02, "{m:?}");
        assert!(m.ik_error < 0.3, "{m:?}");
    }
}
