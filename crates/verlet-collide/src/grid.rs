//! A uniform grid of points in flat arrays: the body stage's broadphase.
//!
//! Each point is entered in the one cell that holds it, counting-sorted into buckets so
//! the whole grid is two arrays reused from one build to the next. When the cells over
//! the points' box centres are few enough (at most [`DENSE_PER_POINT`] a point), each cell
//! is a bucket of its own, row by row, so the cells a query covers in a row are one run of
//! the sorted points; otherwise (a point far from the others would spread a dense grid
//! over empty cells) the buckets are a table indexed by a hash of the cell's coordinates.
//! A point is entered with its box (the ground its disc sweeps this step), in the cell of
//! the box's centre; a query box grown by the largest half-extents of the boxes in cells
//! visits the cells it covers and meets every box that overlaps it, once. A point whose
//! reach is far above the others' (one flung across the scene) is kept out of the cells,
//! so it does not grow every query, and is met by every query whose box it overlaps; a
//! query too large for a hashed grid goes through the points one by one. Either way the
//! cost stays linear in the points, never in the cells.

use verlet_core::Vec2;

/// A query over more cells than this (and than there are points) goes through the points,
/// in a hashed grid.
const MOST_CELLS: i64 = 64;

/// A grid whose cells over the points' box centres number at most this many a point (and
/// 64 more) is laid out densely.
const DENSE_PER_POINT: i64 = 4;

/// The cells of a dense layout: `nx` by `ny` from cell `(x0, y0)`; cell `(cx, cy)` is
/// bucket `(cy - y0) nx + (cx - x0)`.
#[derive(Debug, Clone, Copy, Default)]
struct Dense {
    x0: i32,
    y0: i32,
    nx: i32,
    ny: i32,
}

/// An entered point.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Entry {
    /// The cell, packed.
    key: u64,
    /// The index it was entered under.
    pub item: u32,
    /// Its box: centre and half-extents (m).
    pub x: f32,
    pub y: f32,
    pub hx: f32,
    pub hy: f32,
}

impl Entry {
    #[inline]
    fn overlaps(&self, lo: Vec2, hi: Vec2) -> bool {
        overlaps(
            Vec2::new(self.x, self.y),
            Vec2::new(self.hx, self.hy),
            lo,
            hi,
        )
    }
}

/// Whether the box of centre `at` and half-extents `half` overlaps the box `lo..hi`: the
/// test of [`Grid::query`].
#[inline(always)]
pub(crate) fn overlaps(at: Vec2, half: Vec2, lo: Vec2, hi: Vec2) -> bool {
    at.x + half.x >= lo.x && at.x - half.x <= hi.x && at.y + half.y >= lo.y && at.y - half.y <= hi.y
}

#[inline]
fn pack(cx: i32, cy: i32) -> u64 {
    ((cx as u32 as u64) << 32) | cy as u32 as u64
}

/// The grid (see the module docs).
#[derive(Debug, Clone, Default)]
pub(crate) struct Grid {
    inv_cell: f32,
    mask: u32,
    /// The dense layout, if the grid has one; else the buckets are hashed.
    dense: Option<Dense>,
    /// The largest half-extents of a box in the cells (m).
    reach: Vec2,
    /// Bucket `h` holds `cells[start[h]..start[h + 1]]`.
    start: Vec<u32>,
    cells: Vec<Entry>,
    /// Every point as entered, and the points kept out of the cells.
    points: Vec<Entry>,
    wide: Vec<Entry>,
    /// Scratch: each point's bucket.
    bucket: Vec<u32>,
}

impl Grid {
    /// Forgets every point.
    pub fn clear(&mut self) {
        self.points.clear();
    }

    /// Enters the box of centre `at` and half-extents `half` (m) under `item`.
    #[inline]
    pub fn enter(&mut self, item: u32, at: Vec2, half: Vec2) {
        self.points.push(Entry {
            key: 0,
            item,
            x: at.x,
            y: at.y,
            hx: half.x,
            hy: half.y,
        });
    }

    #[inline]
    fn cell(&self, x: f32) -> i32 {
        // Rounded down by hand: `f32::floor` is a call on a baseline x86-64 target.
        // `as` saturates, and takes NaN to 0: a wild coordinate lands in an edge cell.
        let v = x * self.inv_cell;
        let t = v as i32;
        if (t as f32) > v { t - 1 } else { t }
    }

    #[inline]
    fn hash(&self, key: u64) -> usize {
        let h = key.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        (h >> 32) as usize & self.mask as usize
    }

    /// Sorts the entered boxes into cells of size `cell` (m, finite and > 0); a box with a
    /// half-extent over `widest` (m) is kept out of them.
    pub fn build(&mut self, cell: f32, widest: f32) {
        self.inv_cell = 1.0 / cell;
        self.wide.clear();
        self.bucket.clear();
        self.reach = Vec2::zeros();
        // The cells of the boxes kept in them, and the range they span.
        let (mut lo, mut hi) = ((i32::MAX, i32::MAX), (i32::MIN, i32::MIN));
        for k in 0..self.points.len() {
            let e = self.points[k];
            if !(e.hx <= widest && e.hy <= widest) {
                self.bucket.push(u32::MAX);
                continue;
            }
            self.reach = Vec2::new(self.reach.x.max(e.hx), self.reach.y.max(e.hy));
            let (cx, cy) = (self.cell(e.x), self.cell(e.y));
            (lo, hi) = ((lo.0.min(cx), lo.1.min(cy)), (hi.0.max(cx), hi.1.max(cy)));
            self.points[k].key = pack(cx, cy);
            self.bucket.push(0);
        }
        let span = |a: i32, b: i32| b as i64 - a as i64 + 1;
        let (nx, ny) = (span(lo.0, hi.0), span(lo.1, hi.1));
        let most = DENSE_PER_POINT * self.points.len() as i64 + 64;
        let dense = nx > 0 && nx.checked_mul(ny).is_some_and(|cells| cells <= most);
        self.dense = dense.then_some(Dense {
            x0: lo.0,
            y0: lo.1,
            nx: nx as i32,
            ny: ny as i32,
        });
        let buckets = match self.dense {
            Some(d) => (d.nx * d.ny) as usize,
            None => {
                let buckets = (2 * self.points.len()).next_power_of_two().max(16);
                self.mask = buckets as u32 - 1;
                buckets
            }
        };
        self.start.clear();
        self.start.resize(buckets + 1, 0);
        for k in 0..self.points.len() {
            let e = self.points[k];
            if self.bucket[k] == u32::MAX {
                self.wide.push(e);
                continue;
            }
            let h = match self.dense {
                Some(d) => {
                    let (cx, cy) = ((e.key >> 32) as u32 as i32, e.key as u32 as i32);
                    ((cy - d.y0) * d.nx + (cx - d.x0)) as usize
                }
                None => self.hash(e.key),
            };
            self.bucket[k] = h as u32;
            self.start[h + 1] += 1;
        }
        for h in 0..buckets {
            self.start[h + 1] += self.start[h];
        }
        // Each bucket filled from its end, walking backwards: the points keep their order
        // within a bucket, and `start[h + 1]` comes down to bucket h's first point.
        let n = self.start[buckets] as usize;
        self.cells.clear();
        self.cells.resize(n, Entry::default());
        for k in (0..self.points.len()).rev() {
            let h = self.bucket[k];
            if h == u32::MAX {
                continue;
            }
            let slot = &mut self.start[h as usize + 1];
            *slot -= 1;
            self.cells[*slot as usize] = self.points[k];
        }
        self.start.copy_within(1.., 0);
        self.start[buckets] = n as u32;
    }

    /// Calls `meet` once with every entered box that overlaps the box `lo..hi`.
    #[inline]
    pub fn query(&self, lo: Vec2, hi: Vec2, mut meet: impl FnMut(&Entry)) {
        let r = self.reach;
        let (x0, y0) = (self.cell(lo.x - r.x), self.cell(lo.y - r.y));
        let (x1, y1) = (self.cell(hi.x + r.x), self.cell(hi.y + r.y));
        if let Some(d) = self.dense {
            // The covered cells of each row, cut to the grid's, are one run of buckets.
            let (ax, bx) = (x0.max(d.x0) - d.x0, x1.min(d.x0 + d.nx - 1) - d.x0);
            let (ay, by) = (y0.max(d.y0) - d.y0, y1.min(d.y0 + d.ny - 1) - d.y0);
            if ax <= bx {
                for row in ay..=by {
                    let first = (row * d.nx + ax) as usize;
                    let last = (row * d.nx + bx) as usize;
                    let run = self.start[first] as usize..self.start[last + 1] as usize;
                    for e in &self.cells[run] {
                        if e.overlaps(lo, hi) {
                            meet(e);
                        }
                    }
                }
            }
            self.meet_wide(lo, hi, meet);
            return;
        }
        let count = (x1 as i64 - x0 as i64 + 1) * (y1 as i64 - y0 as i64 + 1);
        if count > MOST_CELLS.max(self.cells.len() as i64) {
            for e in &self.points {
                if e.overlaps(lo, hi) {
                    meet(e);
                }
            }
            return;
        }
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                let key = pack(cx, cy);
                let h = self.hash(key);
                for e in &self.cells[self.start[h] as usize..self.start[h + 1] as usize] {
                    // Other cells share the bucket.
                    if e.key == key && e.overlaps(lo, hi) {
                        meet(e);
                    }
                }
            }
        }
        self.meet_wide(lo, hi, meet);
    }

    /// Calls `meet` with every box kept out of the cells that overlaps `lo..hi`.
    #[inline]
    fn meet_wide(&self, lo: Vec2, hi: Vec2, mut meet: impl FnMut(&Entry)) {
        for e in &self.wide {
            if e.overlaps(lo, hi) {
                meet(e);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use verlet_core::math::vec2;

    /// Every overlapping box once, and no other, against a brute-force check, at cell
    /// sizes from far below to far above the boxes, with some boxes kept out of the
    /// cells: the small cells hashed, the large ones laid out densely.
    #[test]
    fn a_query_meets_each_overlapping_point_once() {
        let mut next = crate::uniform(7);
        let points: Vec<(Vec2, f32)> = (0..300)
            .map(|k| {
                let c = vec2(next() * 10.0 - 5.0, next() * 10.0 - 5.0);
                let r = if k % 50 == 0 { 4.0 } else { next() * 0.3 };
                (c, r)
            })
            .collect();
        let boxes: Vec<(Vec2, Vec2)> = (0..60)
            .map(|k| {
                let c = vec2(next() * 10.0 - 5.0, next() * 10.0 - 5.0);
                let r = if k % 20 == 0 { 6.0 } else { next() * 0.5 };
                (c - vec2(r, r), c + vec2(r, r))
            })
            .collect();
        let mut layouts = Vec::new();
        for cell in [0.01, 0.1, 0.5, 3.0, 100.0] {
            let mut grid = Grid::default();
            grid.clear();
            for (k, (at, r)) in points.iter().enumerate() {
                grid.enter(k as u32, *at, vec2(*r, 0.5 * r));
            }
            grid.build(cell, 1.0);
            layouts.push(grid.dense.is_some());
            for (lo, hi) in &boxes {
                let mut met = Vec::new();
                grid.query(*lo, *hi, |e| met.push(e.item));
                met.sort_unstable();
                let expected: Vec<u32> = (0..points.len() as u32)
                    .filter(|&k| {
                        let (c, r) = points[k as usize];
                        let h = 0.5 * r;
                        c.x + r >= lo.x && c.x - r <= hi.x && c.y + h >= lo.y && c.y - h <= hi.y
                    })
                    .collect();
                assert_eq!(met, expected, "cell {cell}");
            }
        }
        assert_eq!(
            layouts,
            [false, false, true, true, true],
            "dense from 0.5 m cells on"
        );
    }
}
