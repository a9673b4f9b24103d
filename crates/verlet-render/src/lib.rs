//! verlet-render: draws a world to an image, headless — no GPU, no window. Points, links
//! coloured by their strain, filled area bodies and balloons, planes, parry colliders, IK
//! chains and their targets, rasterised with tiny-skia to PNG frames and animated GIFs, or
//! written as SVG.
//!
//! ```
//! use verlet_render::{Canvas, Drawing, View};
//! use verlet_world::{World, WorldConfig, scene::{self, Layers, RopeSpec}};
//! use verlet_constraints::Projection;
//! use verlet_core::math::vec2;
//!
//! let mut world = World::new(WorldConfig::default())?;
//! let layers = Layers::add(&mut world, Projection::Xpbd)?;
//! scene::rope(&mut world, layers.links, &RopeSpec::new(vec2(0.0, 0.0), vec2(1.0, 0.0), 10))?;
//! world.step(1.0 / 60.0)?;
//!
//! let view = View::fit(200, 100, vec2(-1.2, -1.2), vec2(1.2, 0.2))?;
//! let mut canvas = Canvas::new(view)?;
//! canvas.draw(&world, &Drawing::layers(&layers))?;
//! let png = canvas.png()?;
//! assert_eq!(&png[1..4], b"PNG");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! A picture is built in two steps: [`primitives`] turns the stages a [`Drawing`] names
//! into a list of shapes in world coordinates, and a back end draws them — [`Canvas`] into
//! pixels, [`svg`] into text — so the two agree on what is shown. The layer crates gain no
//! rendering dependency: this crate reads their public queries.

#![deny(missing_docs)]

use std::io::Write;

use thiserror::Error;
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};
use verlet_collide::{Colliders, Planes};
use verlet_constraints::{AreaConstraints, Balloons, DistanceConstraints, LimitLinks, Rods};
use verlet_core::math::Vec2;
use verlet_ik::IkChains;
use verlet_world::scene::Layers;
use verlet_world::{StageHandle, World, WorldError};

/// Why a picture could not be made. A call that returns an error drew nothing.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RenderError {
    /// A view's size or scale was out of range.
    #[error("view {what} out of range: {value}")]
    InvalidView {
        /// Which parameter.
        what: &'static str,
        /// The value given.
        value: String,
    },
    /// A stage the drawing names is not in the world.
    #[error(transparent)]
    Stage(#[from] WorldError),
    /// An image could not be encoded.
    #[error("could not encode the image: {0}")]
    Encode(String),
    /// Writing failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// The largest side of a view, in pixels.
pub const MAX_SIDE: u32 = 8192;

/// Which part of the world a picture shows, and at what size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The world point at the picture's centre, in m.
    pub centre: Vec2,
    /// Pixels per metre.
    pub scale: f32,
}

impl View {
    /// A `width` x `height` view of the box from `min` to `max` (m), scaled to fit with a
    /// margin of 5 % and centred. Rejected: a side of 0 or above [`MAX_SIDE`], a box that
    /// is empty or not finite.
    pub fn fit(width: u32, height: u32, min: Vec2, max: Vec2) -> Result<View, RenderError> {
        let size = max - min;
        if !(size.x > 0.0 && size.y > 0.0 && size.x.is_finite() && size.y.is_finite()) {
            return Err(RenderError::InvalidView {
                what: "box",
                value: format!("{min:?} to {max:?}"),
            });
        }
        let scale = 0.95 * (width as f32 / size.x).min(height as f32 / size.y);
        View {
            width,
            height,
            centre: (min + max) * 0.5,
            scale,
        }
        .checked()
    }

    fn checked(self) -> Result<View, RenderError> {
        for (what, side) in [("width", self.width), ("height", self.height)] {
            if side == 0 || side > MAX_SIDE {
                return Err(RenderError::InvalidView {
                    what,
                    value: side.to_string(),
                });
            }
        }
        if !(self.scale > 0.0 && self.scale.is_finite()) {
            return Err(RenderError::InvalidView {
                what: "scale",
                value: self.scale.to_string(),
            });
        }
        Ok(self)
    }

    /// Where the world point `p` (m) lands in the picture, in pixels from its top left.
    pub fn to_pixel(&self, p: Vec2) -> (f32, f32) {
        let d = (p - self.centre) * self.scale;
        (
            self.width as f32 * 0.5 + d.x,
            self.height as f32 * 0.5 - d.y,
        )
    }
}

/// The stages whose bodies a picture shows. Points are drawn unless [`points`](Self::points)
/// is off.
#[derive(Debug, Clone, Default)]
pub struct Drawing {
    /// Distance constraints, each link coloured by its strain.
    pub links: Vec<StageHandle<DistanceConstraints>>,
    /// Limit links; broken ones are not drawn.
    pub limits: Vec<StageHandle<LimitLinks>>,
    /// Rods, their segments coloured by strain.
    pub rods: Vec<StageHandle<Rods>>,
    /// Area bodies, filled.
    pub areas: Vec<StageHandle<AreaConstraints>>,
    /// Balloons, filled.
    pub balloons: Vec<StageHandle<Balloons>>,
    /// Planes, as the half-plane behind them.
    pub planes: Vec<StageHandle<Planes>>,
    /// Colliders, filled.
    pub colliders: Vec<StageHandle<Colliders>>,
    /// IK chains and their targets.
    pub chains: Vec<StageHandle<IkChains>>,
    /// Whether to draw every point, with its radius (at least a pixel and a half).
    pub points: bool,
}

impl Drawing {
    /// Everything in the stages of `layers`.
    pub fn layers(layers: &Layers) -> Self {
        Drawing {
            links: vec![layers.links],
            areas: vec![layers.areas],
            planes: vec![layers.planes],
            chains: vec![layers.chains],
            points: true,
            ..Default::default()
        }
    }
}

/// An RGBA colour, not premultiplied.
pub type Rgba = [u8; 4];

/// One shape of a picture, in world coordinates (m).
#[derive(Debug, Clone, PartialEq)]
pub enum Primitive {
    /// A filled polygon.
    Polygon {
        /// Its corners, in order.
        corners: Vec<Vec2>,
        /// Its fill.
        fill: Rgba,
    },
    /// A line segment `width` pixels wide.
    Line {
        /// One end.
        from: Vec2,
        /// The other.
        to: Vec2,
        /// Its colour.
        colour: Rgba,
        /// Its width in pixels.
        width: f32,
    },
    /// A filled disc of `radius` m (or, at the least, `min_pixels` pixels).
    Disc {
        /// Its centre.
        centre: Vec2,
        /// Its radius in m.
        radius: f32,
        /// Its smallest radius in pixels.
        min_pixels: f32,
        /// Its fill.
        fill: Rgba,
    },
    /// A ring `radius` pixels across: a marker, such as an IK target.
    Marker {
        /// Its centre.
        centre: Vec2,
        /// Its radius in pixels.
        radius: f32,
        /// Its colour.
        colour: Rgba,
    },
}

/// The background of every picture.
pub const BACKGROUND: Rgba = [248, 247, 242, 255];
const GROUND: Rgba = [96, 92, 84, 255];
const ROCK: Rgba = [150, 146, 136, 255];
const JELLY: Rgba = [120, 176, 222, 255];
const GAS: Rgba = [242, 178, 120, 255];
const POINT: Rgba = [40, 40, 48, 255];
const CHAIN: Rgba = [46, 150, 86, 255];
const TARGET: Rgba = [214, 120, 20, 255];

/// A link's colour for a strain (`|length - rest| / rest`): slate at rest, through amber,
/// to red at 5 % and beyond.
pub fn strain_colour(strain: f32) -> Rgba {
    let t = (strain / 0.05).clamp(0.0, 1.0);
    let (calm, hot) = ([52.0, 62.0, 86.0], [220.0, 48.0, 40.0]);
    let mix = |k: usize| (calm[k] + (hot[k] - calm[k]) * t) as u8;
    [mix(0), mix(1), mix(2), 255]
}

fn strained(points: &verlet_core::Points, a: usize, b: usize, rest: f32) -> Rgba {
    match (points.position(a), points.position(b)) {
        (Some(pa), Some(pb)) if rest > 0.0 => strain_colour(((pb - pa).norm() - rest).abs() / rest),
        _ => strain_colour(0.0),
    }
}

/// The shapes that show `drawing` of `world`, back to front: planes, colliders, filled
/// bodies, links, chains, points, targets. Rejected: a stage the drawing names that is not
/// in the world.
pub fn primitives(world: &World, drawing: &Drawing) -> Result<Vec<Primitive>, RenderError> {
    let points = world.points();
    let at = |i: usize| points.position(i).unwrap_or_else(Vec2::zeros);
    let mut out = Vec::new();
    for &h in &drawing.planes {
        let planes = world.stage(h)?;
        for k in 0..planes.len() {
            let Some(plane) = planes.plane(k) else {
                continue;
            };
            // The solid side, as a large quad behind the surface.
            let (n, o) = (plane.normal(), plane.offset());
            let base = n * o;
            let along = Vec2::new(-n.y, n.x) * 1e4;
            let deep = -n * 1e4;
            out.push(Primitive::Polygon {
                corners: vec![
                    base - along,
                    base + along,
                    base + along + deep,
                    base - along + deep,
                ],
                fill: GROUND,
            });
        }
    }
    for &h in &drawing.colliders {
        let colliders = world.stage(h)?;
        for k in 0..colliders.len() {
            if let Some(c) = colliders.collider(k) {
                collider_shapes(c, &mut out);
            }
        }
    }
    for &h in &drawing.areas {
        let areas = world.stage(h)?;
        for k in 0..areas.len() {
            let corners = areas.polygon(k).into_iter().flatten().map(at).collect();
            out.push(Primitive::Polygon {
                corners,
                fill: JELLY,
            });
        }
    }
    for &h in &drawing.balloons {
        let balloons = world.stage(h)?;
        for k in 0..balloons.len() {
            let corners = balloons.polygon(k).into_iter().flatten().map(at).collect();
            out.push(Primitive::Polygon { corners, fill: GAS });
        }
    }
    let line = |from, to, colour| Primitive::Line {
        from,
        to,
        colour,
        width: 1.5,
    };
    for &h in &drawing.links {
        let links = world.stage(h)?;
        for k in 0..links.len() {
            if let (Some((a, b)), Some(rest)) = (links.points(k), links.rest_length(k)) {
                out.push(line(at(a), at(b), strained(points, a, b, rest)));
            }
        }
    }
    for &h in &drawing.limits {
        let limits = world.stage(h)?;
        for k in 0..limits.len() {
            if limits.is_broken(k) != Some(false) {
                continue;
            }
            if let (Some((a, b)), Some(limit)) = (limits.points(k), limits.limit(k)) {
                let len = (at(b) - at(a)).norm();
                let end = len.clamp(limit.min, limit.max);
                out.push(line(at(a), at(b), strained(points, a, b, end)));
            }
        }
    }
    for &h in &drawing.rods {
        let rods = world.stage(h)?;
        for k in 0..rods.len() {
            let chain: Vec<usize> = rods.chain(k).into_iter().flatten().collect();
            for pair in chain.windows(2) {
                out.push(line(at(pair[0]), at(pair[1]), strain_colour(0.0)));
            }
        }
    }
    let mut targets = Vec::new();
    for &h in &drawing.chains {
        let chains = world.stage(h)?;
        for k in 0..chains.len() {
            let chain: Vec<usize> = chains.chain(k).into_iter().flatten().collect();
            for pair in chain.windows(2) {
                out.push(Primitive::Line {
                    from: at(pair[0]),
                    to: at(pair[1]),
                    colour: CHAIN,
                    width: 3.0,
                });
            }
            if let Some(t) = chains.target(k) {
                targets.push(t);
            }
        }
    }
    if drawing.points {
        for i in 0..points.len() {
            out.push(Primitive::Disc {
                centre: at(i),
                radius: points.radius(i).unwrap_or(0.0),
                min_pixels: 1.5,
                fill: POINT,
            });
        }
    }
    out.extend(targets.into_iter().map(|centre| Primitive::Marker {
        centre,
        radius: 5.0,
        colour: TARGET,
    }));
    Ok(out)
}

/// The shapes of one collider: its exact outline for balls, cuboids, capsules, triangles,
/// convex polygons, segments, polylines and heightfields, its bounding box for the rest.
fn collider_shapes(c: &verlet_collide::Collider, out: &mut Vec<Primitive>) {
    let (shape, pose) = (c.shape(), c.pose());
    let world = |p: verlet_core::math::Point2| (pose * p).coords;
    let polygon = |corners: Vec<Vec2>| Primitive::Polygon {
        corners,
        fill: ROCK,
    };
    let segment = |a, b| Primitive::Line {
        from: a,
        to: b,
        colour: GROUND,
        width: 3.0,
    };
    if let Some(ball) = shape.as_ball() {
        out.push(Primitive::Disc {
            centre: pose.translation.vector,
            radius: ball.radius,
            min_pixels: 1.0,
            fill: ROCK,
        });
    } else if let Some(cuboid) = shape.as_cuboid() {
        let h = cuboid.half_extents;
        let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
        let corners = corners.map(|(x, y)| world(verlet_core::math::Point2::new(x * h.x, y * h.y)));
        out.push(polygon(corners.to_vec()));
    } else if let Some(capsule) = shape.as_capsule() {
        let (a, b) = (world(capsule.segment.a), world(capsule.segment.b));
        let r = capsule.radius;
        let side = verlet_core::math::try_normalize(b - a)
            .map_or(Vec2::zeros(), |d| Vec2::new(-d.y, d.x) * r);
        out.push(polygon(vec![a - side, b - side, b + side, a + side]));
        for centre in [a, b] {
            out.push(Primitive::Disc {
                centre,
                radius: r,
                min_pixels: 1.0,
                fill: ROCK,
            });
        }
    } else if let Some(t) = shape.as_triangle() {
        out.push(polygon(vec![world(t.a), world(t.b), world(t.c)]));
    } else if let Some(p) = shape.as_convex_polygon() {
        out.push(polygon(p.points().iter().map(|&q| world(q)).collect()));
    } else if let Some(s) = shape.as_segment() {
        out.push(segment(world(s.a), world(s.b)));
    } else if let Some(line) = shape.as_polyline() {
        for s in line.segments() {
            out.push(segment(world(s.a), world(s.b)));
        }
    } else if let Some(field) = shape.as_heightfield() {
        let mut top = Vec::new();
        for s in field.segments() {
            let (a, b) = (world(s.a), world(s.b));
            out.push(segment(a, b));
            top.push((a, b));
        }
        // The solid below the surface, one strip a cell.
        for (a, b) in top {
            out.push(polygon(vec![
                a,
                b,
                Vec2::new(b.x, b.y - 1e3),
                Vec2::new(a.x, a.y - 1e3),
            ]));
        }
    } else {
        let aabb = shape.compute_aabb(pose);
        let (lo, hi) = (aabb.mins.coords, aabb.maxs.coords);
        out.push(polygon(vec![
            lo,
            Vec2::new(hi.x, lo.y),
            hi,
            Vec2::new(lo.x, hi.y),
        ]));
    }
}

/// A picture in pixels.
#[derive(Debug, Clone)]
pub struct Canvas {
    pixmap: Pixmap,
    view: View,
}

impl Canvas {
    /// A blank picture of `view`, filled with [`BACKGROUND`].
    pub fn new(view: View) -> Result<Canvas, RenderError> {
        let view = view.checked()?;
        let mut pixmap = Pixmap::new(view.width, view.height).ok_or(RenderError::InvalidView {
            what: "size",
            value: format!("{} x {}", view.width, view.height),
        })?;
        pixmap.fill(colour(BACKGROUND));
        Ok(Canvas { pixmap, view })
    }

    /// The view the picture shows.
    pub fn view(&self) -> &View {
        &self.view
    }

    /// Clears the picture and draws `drawing` of `world` into it.
    pub fn draw(&mut self, world: &World, drawing: &Drawing) -> Result<(), RenderError> {
        let shapes = primitives(world, drawing)?;
        self.pixmap.fill(colour(BACKGROUND));
        for shape in &shapes {
            self.paint(shape);
        }
        Ok(())
    }

    fn paint(&mut self, shape: &Primitive) {
        let v = self.view;
        // Each shape is a path, filled or stroked.
        let (path, colour_of, stroke) = match shape {
            Primitive::Polygon { corners, fill } => {
                let mut pb = PathBuilder::new();
                for (k, &c) in corners.iter().enumerate() {
                    let (x, y) = v.to_pixel(c);
                    if k == 0 {
                        pb.move_to(x, y);
                    } else {
                        pb.line_to(x, y);
                    }
                }
                pb.close();
                (pb.finish(), *fill, None)
            }
            Primitive::Line {
                from,
                to,
                colour,
                width,
            } => {
                let mut pb = PathBuilder::new();
                let ((x0, y0), (x1, y1)) = (v.to_pixel(*from), v.to_pixel(*to));
                pb.move_to(x0, y0);
                pb.line_to(x1, y1);
                (pb.finish(), *colour, Some(*width))
            }
            Primitive::Disc {
                centre,
                radius,
                min_pixels,
                fill,
            } => {
                let (x, y) = v.to_pixel(*centre);
                let r = (radius * v.scale).max(*min_pixels);
                (PathBuilder::from_circle(x, y, r), *fill, None)
            }
            Primitive::Marker {
                centre,
                radius,
                colour,
            } => {
                let (x, y) = v.to_pixel(*centre);
                (PathBuilder::from_circle(x, y, *radius), *colour, Some(2.0))
            }
        };
        let Some(path) = path else {
            return; // degenerate: nothing to draw
        };
        let mut paint = Paint {
            anti_alias: true,
            ..Paint::default()
        };
        paint.set_color(colour(colour_of));
        let id = Transform::identity();
        match stroke {
            None => self
                .pixmap
                .fill_path(&path, &paint, FillRule::Winding, id, None),
            Some(width) => {
                let stroke = Stroke {
                    width,
                    ..Stroke::default()
                };
                self.pixmap.stroke_path(&path, &paint, &stroke, id, None);
            }
        }
    }

    /// The colour of the pixel at (`x`, `y`) from the top left, or `None` outside.
    pub fn pixel(&self, x: u32, y: u32) -> Option<Rgba> {
        if x >= self.view.width || y >= self.view.height {
            return None;
        }
        let p = self.pixmap.pixel(x, y)?.demultiply();
        Some([p.red(), p.green(), p.blue(), p.alpha()])
    }

    /// The picture as a PNG file's bytes.
    pub fn png(&self) -> Result<Vec<u8>, RenderError> {
        self.pixmap
            .encode_png()
            .map_err(|e| RenderError::Encode(e.to_string()))
    }
}

fn colour(c: Rgba) -> Color {
    Color::from_rgba8(c[0], c[1], c[2], c[3])
}

/// An animated GIF being written: one [`Canvas`] a frame, looping forever.
pub struct GifWriter<W: Write> {
    encoder: gif::Encoder<W>,
    width: u16,
    height: u16,
    rgba: Vec<u8>,
}

impl<W: Write> GifWriter<W> {
    /// Starts a GIF of `width` x `height` pixels (at most 65,535 each) on `out`.
    pub fn new(out: W, width: u32, height: u32) -> Result<Self, RenderError> {
        let side = |what, v: u32| {
            u16::try_from(v).map_err(|_| RenderError::InvalidView {
                what,
                value: v.to_string(),
            })
        };
        let (w, h) = (side("width", width)?, side("height", height)?);
        let mut encoder =
            gif::Encoder::new(out, w, h, &[]).map_err(|e| RenderError::Encode(e.to_string()))?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .map_err(|e| RenderError::Encode(e.to_string()))?;
        Ok(GifWriter {
            encoder,
            width: w,
            height: h,
            rgba: Vec::new(),
        })
    }

    /// Appends `canvas` as a frame shown for `delay` hundredths of a second. Rejected: a
    /// canvas of another size than the GIF's.
    pub fn frame(&mut self, canvas: &Canvas, delay: u16) -> Result<(), RenderError> {
        let (w, h) = (canvas.view.width, canvas.view.height);
        if (w, h) != (self.width as u32, self.height as u32) {
            return Err(RenderError::InvalidView {
                what: "frame size",
                value: format!("{w} x {h}, the GIF is {} x {}", self.width, self.height),
            });
        }
        // The background is opaque, so the premultiplied pixels are the plain ones.
        self.rgba.clear();
        self.rgba.extend_from_slice(canvas.pixmap.data());
        let mut frame = gif::Frame::from_rgba_speed(self.width, self.height, &mut self.rgba, 10);
        frame.delay = delay;
        self.encoder
            .write_frame(&frame)
            .map_err(|e| RenderError::Encode(e.to_string()))
    }
}

/// `drawing` of `world` in `view` as an SVG document.
pub fn svg(world: &World, drawing: &Drawing, view: &View) -> Result<String, RenderError> {
    use std::fmt::Write as _;
    let view = view.checked()?;
    let shapes = primitives(world, drawing)?;
    let hex = |c: Rgba| format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]);
    let mut s = String::new();
    let (w, h) = (view.width, view.height);
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">"#
    );
    let _ = writeln!(
        s,
        r#"<rect width="{w}" height="{h}" fill="{}"/>"#,
        hex(BACKGROUND)
    );
    for shape in &shapes {
        match shape {
            Primitive::Polygon { corners, fill } => {
                let pts: Vec<String> = corners
                    .iter()
                    .map(|&c| {
                        let (x, y) = view.to_pixel(c);
                        format!("{x:.2},{y:.2}")
                    })
                    .collect();
                let _ = writeln!(
                    s,
                    r#"<polygon points="{}" fill="{}"/>"#,
                    pts.join(" "),
                    hex(*fill)
                );
            }
            Primitive::Line {
                from,
                to,
                colour,
                width,
            } => {
                let ((x0, y0), (x1, y1)) = (view.to_pixel(*from), view.to_pixel(*to));
                let _ = writeln!(
                    s,
                    r#"<line x1="{x0:.2}" y1="{y0:.2}" x2="{x1:.2}" y2="{y1:.2}" stroke="{}" stroke-width="{width}"/>"#,
                    hex(*colour)
                );
            }
            Primitive::Disc {
                centre,
                radius,
                min_pixels,
                fill,
            } => {
                let (x, y) = view.to_pixel(*centre);
                let r = (radius * view.scale).max(*min_pixels);
                let _ = writeln!(
                    s,
                    r#"<circle cx="{x:.2}" cy="{y:.2}" r="{r:.2}" fill="{}"/>"#,
                    hex(*fill)
                );
            }
            Primitive::Marker {
                centre,
                radius,
                colour,
            } => {
                let (x, y) = view.to_pixel(*centre);
                let _ = writeln!(
                    s,
                    r#"<circle cx="{x:.2}" cy="{y:.2}" r="{radius}" fill="none" stroke="{}" stroke-width="2"/>"#,
                    hex(*colour)
                );
            }
        }
    }
    s.push_str("</svg>\n");
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use verlet_constraints::Projection;
    use verlet_core::math::vec2;
    use verlet_world::WorldConfig;
    use verlet_world::scene::{self, BlobSpec, RopeSpec};

    /// A blob resting on the ground at x = 1 and a rope hung at x = -1, unstepped.
    fn fixed() -> (World, Drawing) {
        let mut w = World::new(WorldConfig::default()).unwrap();
        let l = Layers::add(&mut w, Projection::Xpbd).unwrap();
        l.add_ground(&mut w, 0.0, verlet_collide::Material::default())
            .unwrap();
        scene::blob(
            &mut w,
            l.links,
            l.areas,
            &BlobSpec::new(vec2(1.0, 0.5), 0.5, 24),
        )
        .unwrap();
        let rope = RopeSpec::new(vec2(-1.0, 1.8), vec2(-1.0, 0.8), 10);
        scene::rope(&mut w, l.links, &rope).unwrap();
        (w, Drawing::layers(&l))
    }

    #[test]
    fn a_fixed_scene_draws_its_bodies_where_they_are() {
        let (w, drawing) = fixed();
        let view = View::fit(200, 120, vec2(-2.0, -0.4), vec2(2.0, 2.0)).unwrap();
        let mut canvas = Canvas::new(view).unwrap();
        canvas.draw(&w, &drawing).unwrap();
        let px = |p: Vec2| {
            let (x, y) = view.to_pixel(p);
            canvas.pixel(x as u32, y as u32).unwrap()
        };
        assert_eq!(px(vec2(1.0, 0.5)), JELLY, "the blob is filled");
        assert_eq!(px(vec2(0.0, -0.2)), GROUND, "the ground is under y = 0");
        assert_eq!(px(vec2(-1.8, 1.8)), BACKGROUND, "the sky is empty");
        let rope = px(vec2(-1.0, 1.3));
        assert_ne!(rope, BACKGROUND, "the rope is drawn");
        assert!(canvas.pixel(200, 0).is_none());
        let png = canvas.png().unwrap();
        assert_eq!(&png[1..4], b"PNG");
        // The PNG's header gives its size: width and height, big-endian, at bytes 16..24.
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 200);
        assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 120);
    }

    #[test]
    fn svg_and_gif_hold_the_same_scene() {
        let (w, drawing) = fixed();
        let view = View::fit(160, 90, vec2(-2.0, -0.4), vec2(2.0, 2.0)).unwrap();
        let text = svg(&w, &drawing, &view).unwrap();
        assert!(text.starts_with("<svg"));
        assert_eq!(
            text.matches("<polygon").count(),
            2,
            "the ground and the blob"
        );
        assert_eq!(text.matches("<line").count(), 24 + 10, "every link");
        let canvas = {
            let mut c = Canvas::new(view).unwrap();
            c.draw(&w, &drawing).unwrap();
            c
        };
        let mut bytes = Vec::new();
        {
            let mut gif = GifWriter::new(&mut bytes, 160, 90).unwrap();
            gif.frame(&canvas, 3).unwrap();
            gif.frame(&canvas, 3).unwrap();
            let other =
                Canvas::new(View::fit(80, 90, vec2(0.0, 0.0), vec2(1.0, 1.0)).unwrap()).unwrap();
            assert!(gif.frame(&other, 3).is_err(), "a frame of another size");
        }
        assert_eq!(&bytes[..6], b"GIF89a");
    }

    #[test]
    fn bad_views_are_refused() {
        let (lo, hi) = (vec2(0.0, 0.0), vec2(1.0, 1.0));
        assert!(View::fit(0, 10, lo, hi).is_err());
        assert!(View::fit(10, MAX_SIDE + 1, lo, hi).is_err());
        assert!(View::fit(10, 10, hi, lo).is_err());
        assert!(View::fit(10, 10, lo, vec2(f32::NAN, 1.0)).is_err());
    }
}
