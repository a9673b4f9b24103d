//! Snapshots: a running world saved whole, restored, and stepped on bit for bit.

use verlet_core::island::Sleeping;
use verlet_core::snapshot::{StateReader, StateWriter};
use verlet_core::{Damping, Vec2};

use super::{Sleep, World, WorldConfig};
use crate::error::WorldError;

/// The first bytes of every snapshot.
const MAGIC: &[u8; 8] = b"VERLETSS";
/// The format's version; a snapshot of another is refused. Version 2: the contact stages
/// keep how far each point has slid, not whether it slid. Version 3: sleeping has a
/// jitter, and the islands keep where their points were when their clocks started.
const VERSION: u32 = 3;

/// A world's state at one moment, as bytes: [`World::snapshot`] takes it,
/// [`World::restore`] puts it back, [`Snapshot::to_bytes`] and [`Snapshot::from_bytes`]
/// carry it through a file.
///
/// It holds everything stepping changes: every column of every point, the clock, the last
/// substep length, the step count, the settings, the islands with their clocks and sleep,
/// and each stage's state ([`verlet_core::Stage::save_state`]): multipliers, friction and
/// contact records, held IK poses, broken links, and what programs animate as a world runs
/// (IK and handle targets, rest lengths, area targets, gas amounts, collider poses and
/// velocities). It does not hold the structure — which stages there are, which points
/// each constraint joins — but checks it, and other parameters (materials, compliances,
/// limits, solver settings) are the receiving world's own: it restores onto a world built
/// the same way (the same code, or the same scene file), which may be the world it was
/// taken of.
///
/// The bytes end with a checksum: a snapshot corrupted or cut short is refused by
/// [`Snapshot::from_bytes`], and one of another world by [`World::restore`], which then
/// leaves the world as it was.
///
/// ```
/// use verlet_world::{World, WorldConfig, Snapshot};
/// use verlet_core::{Point, math::vec2};
///
/// let mut world = World::new(WorldConfig::default())?;
/// world.add_point(Point::new(vec2(0.0, 10.0)).with_velocity(vec2(1.0, 0.0)))?;
/// world.step(1.0 / 60.0)?;
/// let saved = Snapshot::from_bytes(world.snapshot()?.to_bytes())?;
/// for _ in 0..30 {
///     world.step(1.0 / 60.0)?;
/// }
/// let later = world.points().position(0);
/// world.restore(&saved)?;
/// for _ in 0..30 {
///     world.step(1.0 / 60.0)?;
/// }
/// assert_eq!(world.points().position(0), later, "the same bits");
/// # Ok::<(), verlet_world::WorldError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Snapshot {
    bytes: Vec<u8>,
}

fn corrupt(why: impl Into<String>) -> WorldError {
    WorldError::BadSnapshot(why.into())
}

/// FNV-1a, 64 bits: enough to tell a snapshot damaged in storage from a sound one.
fn checksum(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

impl Snapshot {
    fn seal(body: &[u8]) -> Snapshot {
        let mut bytes = Vec::with_capacity(body.len() + 28);
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&VERSION.to_le_bytes());
        bytes.extend_from_slice(&(body.len() as u64).to_le_bytes());
        bytes.extend_from_slice(body);
        bytes.extend_from_slice(&checksum(body).to_le_bytes());
        Snapshot { bytes }
    }

    /// The state, checked: the magic, the version, the length and the checksum.
    fn body(&self) -> Result<&[u8], WorldError> {
        let b = &self.bytes;
        if b.len() < 28 || &b[..8] != MAGIC {
            return Err(corrupt("not a verlet snapshot"));
        }
        let version = u32::from_le_bytes([b[8], b[9], b[10], b[11]]);
        if version != VERSION {
            return Err(corrupt(format!(
                "format version {version}; this build reads {VERSION}"
            )));
        }
        let mut len = [0u8; 8];
        len.copy_from_slice(&b[12..20]);
        let len = u64::from_le_bytes(len);
        if len != (b.len() - 28) as u64 {
            return Err(corrupt(format!(
                "{} bytes of state where the header says {len}: cut short or padded",
                b.len() - 28
            )));
        }
        let (body, sum) = b[20..].split_at(b.len() - 28);
        let mut want = [0u8; 8];
        want.copy_from_slice(sum);
        if checksum(body) != u64::from_le_bytes(want) {
            return Err(corrupt(
                "the checksum does not match: the bytes were damaged",
            ));
        }
        Ok(body)
    }

    /// The snapshot as bytes, to store.
    pub fn to_bytes(&self) -> Vec<u8> {
        self.bytes.clone()
    }

    /// The snapshot as bytes, borrowed.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// A snapshot from stored bytes, refused ([`WorldError::BadSnapshot`]) unless they are
    /// a whole, undamaged snapshot of this format.
    pub fn from_bytes(bytes: Vec<u8>) -> Result<Snapshot, WorldError> {
        let s = Snapshot { bytes };
        s.body()?;
        Ok(s)
    }

    /// Its size, in bytes.
    pub fn len(&self) -> usize {
        self.bytes.len()
    }

    /// Whether it is empty (never, for a snapshot taken by [`World::snapshot`]).
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }
}

impl World {
    /// Saves the world's state (see [`Snapshot`] for what it holds). Refused, with
    /// [`verlet_core::CoreError::NoState`], when a stage cannot save its state (a user's stage that
    /// does not write [`verlet_core::Stage::save_state`]).
    pub fn snapshot(&self) -> Result<Snapshot, WorldError> {
        let mut w = StateWriter::new();
        let c = &self.config;
        w.f32(c.gravity.x);
        w.f32(c.gravity.y);
        w.f32(c.damping.rate());
        w.u32(c.substeps);
        w.u32(c.iterations);
        w.bool(c.tolerance.is_some());
        w.f32(c.tolerance.unwrap_or(0.0));
        w.bool(c.sleep.is_some());
        let sleep = c.sleep.unwrap_or_default();
        w.f32(sleep.speed);
        w.f32(sleep.time);
        w.f32(sleep.jitter);
        w.f64(self.time);
        w.f32(self.last_h);
        w.bool(self.forced);
        w.u64(self.stats.steps);
        self.points.save_state(&mut w);
        self.islands.save_state(&mut w);
        w.u32s(&self.repaired);
        w.u64(self.stages.len() as u64);
        let mut stage = StateWriter::new();
        for e in &self.stages {
            w.block(e.stage.name().as_bytes());
            // Whether it hears which points sleep. Not whether it is quarantined: that is
            // the receiving world's own finding about the stage, never the bytes'.
            w.bool(e.couples);
            stage.clear();
            e.stage.save_state(&mut stage)?;
            w.block(stage.bytes());
        }
        Ok(Snapshot::seal(w.bytes()))
    }

    /// Puts back the state `snapshot` holds, so that the world steps on from it exactly as
    /// the world it was taken of did. Refused, with the world left as it was: a snapshot
    /// of a world of another structure (other stages, other points, other constraints),
    /// or one whose contents do not fit ([`WorldError::BadSnapshot`], [`verlet_core::CoreError`]);
    /// and, as [`World::snapshot`] is, a world with a stage that cannot save its state (the
    /// state it had is saved first, to go back to).
    pub fn restore(&mut self, snapshot: &Snapshot) -> Result<(), WorldError> {
        let body = snapshot.body()?;
        // The state now, to go back to if the snapshot is refused halfway.
        let backup = self.snapshot()?;
        let refused = match self.load(body) {
            Ok(()) => return Ok(()),
            Err(e) => e,
        };
        let undone = backup.body().and_then(|b| self.load(b));
        debug_assert!(undone.is_ok(), "a world's own state fits it: {undone:?}");
        Err(refused)
    }

    fn load(&mut self, body: &[u8]) -> Result<(), WorldError> {
        let mut r = StateReader::new(body);
        let gravity = Vec2::new(r.f32("gravity")?, r.f32("gravity")?);
        let damping = Damping::from_rate(r.f32("damping")?)?;
        let (substeps, iterations) = (r.u32("substeps")?, r.u32("iterations")?);
        let tolerance = r.bool("tolerance")?;
        let tolerance = Some(r.f32("tolerance")?).filter(|_| tolerance);
        let sleep = r.bool("sleep")?;
        let sleep = Some(Sleep {
            speed: r.f32("sleep speed")?,
            time: r.f32("sleep time")?,
            jitter: r.f32("sleep jitter")?,
        })
        .filter(|_| sleep);
        let config = WorldConfig {
            gravity,
            damping,
            substeps,
            iterations,
            tolerance,
            sleep,
            max_points: self.config.max_points,
        };
        config.validate()?;
        let time = r.f64("time")?;
        let last_h = r.f32("substep length")?;
        if !(time.is_finite() && last_h.is_finite() && last_h >= 0.0) {
            return Err(corrupt("the clock is not finite"));
        }
        let forced = r.bool("forces")?;
        let steps = r.u64("steps")?;
        self.points.load_state(&mut r)?;
        let n = self.points.len();
        self.islands.load_state(&mut r, n)?;
        let mut repaired = std::mem::take(&mut self.repaired);
        r.u32s_upto("repaired points", n, &mut repaired)?;
        if repaired.iter().any(|&i| i as usize >= n) {
            return Err(corrupt("a repaired point out of range"));
        }
        self.repaired = repaired;
        let count = r.u64("stages")?;
        if count != self.stages.len() as u64 {
            return Err(corrupt(format!(
                "{count} stages where the world has {}: another world",
                self.stages.len()
            )));
        }
        for e in &mut self.stages {
            let name = r.block("stage name")?;
            if name != e.stage.name().as_bytes() {
                return Err(corrupt(format!(
                    "stage {:?} where the world has {:?}: another world",
                    String::from_utf8_lossy(name),
                    e.stage.name()
                )));
            }
            e.couples = r.bool("couples")?;
            let mut state = StateReader::new(r.block("stage state")?);
            e.stage.load_state(&mut state, n)?;
            state.finish(e.stage.name())?;
        }
        r.finish("the world")?;
        self.config = config;
        self.time = time;
        self.last_h = last_h;
        self.forced = forced;
        self.stats.steps = steps;
        // The stages learn which points sleep, as after any change of them: with sleeping
        // off, that none does, whatever slept before the restore.
        if self.config.sleep.is_some() {
            self.islands.refill();
        }
        let none = Sleeping::none();
        let sleeping = if self.config.sleep.is_some() {
            self.islands.sleeping()
        } else {
            none
        };
        for e in self.stages.iter_mut().filter(|e| e.couples) {
            e.stage.set_sleeping(&sleeping);
        }
        Ok(())
    }
}
