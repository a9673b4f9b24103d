//! The direct solver for chains and trees of distance constraints.
//!
//! Gauss-Seidel moves one constraint at a time, so a correction crosses a chain of `n` links
//! one link per sweep, and a light chain holding a heavy mass hardly moves the mass at all:
//! the chain stretches, more the larger the mass ratio. The fix ("Direct position-based
//! solver for stiff rods", Deul et al. 2018) is to solve for every multiplier at once: each
//! solver iteration is one Newton step `A dl = -C - alpha~ lambda` on the whole structure,
//! and a few steps converge at any mass ratio.
//!
//! Link `e` runs from its point `a` to its point `b` along the unit direction `n_e`, and its
//! correction is applied along `m_e` (`n_e` for PBD and XPBD, the start-of-substep direction
//! for SHAKE). With `s_e(p)` = +1 if `p` is `e`'s `b`, -1 if its `a`:
//!
//! - `A_ee = (w_a + w_b) (n_e . m_e) + alpha~_e`,
//! - `A_ef = s_e(p) s_f(p) w_p (n_e . m_f)` for links `e`, `f` that share the point `p`.
//!
//! When the links form a forest (no loops), the links can be eliminated *leaf first*: a link
//! one of whose points has no other link left. Its remaining neighbours then all meet at its
//! other point, where they already couple to one another, so eliminating it creates no new
//! entry. The factorisation costs the sum over points of (links at the point)^2: O(n) for a
//! chain and for any tree of bounded branching. A chain (no point with more than two links)
//! is laid out end to end instead, so its system is tridiagonal and solved by the Thomas
//! algorithm with no per-point blocks at all.
//!
//! A set switched to [`Solver::Direct`] must be a forest: the set checks that as links are
//! added and refuses a link that would close a loop.

use crate::error::ConstraintError;

/// How a distance-constraint set solves for its corrections.
///
/// | solver | order | topology | for |
/// |---|---|---|---|
/// | [`Auto`](Solver::Auto) (the default) | `Direct` while the set has no loop, `Mesh` once it has one | any | everything: the accurate choice, re-made after every structural edit |
/// | [`Direct`](Solver::Direct) | every chain or tree at once, exactly | no loops | heavy loads on light chains, inextensible ropes and skeletons |
/// | [`Mesh`](Solver::Mesh) | a spanning forest exactly, then the other links by colour | any | cloth, rings and other sets with loops (see [`crate::mesh`]) |
/// | [`Coloured`](Solver::Coloured) | colour by colour; vectorised, parallel | any | the cheapest sweep of a large set, where stretch does not matter |
/// | [`GaussSeidel`](Solver::GaussSeidel) | insertion order, one at a time | any | the classic loop, to compare against; with loops at one iteration, forward then back (see [`crate::mesh`]) |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Solver {
    /// Chosen from the set's structure: [`Direct`](Solver::Direct) while its links form a
    /// forest (chains and trees), [`Mesh`](Solver::Mesh) once a link closes a loop, and
    /// chosen again when links are removed. [`DistanceConstraints::solver_in_use`]
    /// says which.
    ///
    /// [`DistanceConstraints::solver_in_use`]: crate::DistanceConstraints::solver_in_use
    #[default]
    Auto,
    /// Gauss-Seidel: one constraint at a time, in insertion order. Any topology. A set
    /// whose links close a loop, stepped at one iteration per substep, sweeps forward and
    /// then back, since one sweep in one direction can diverge there (see [`crate::mesh`]).
    GaussSeidel,
    /// Graph-coloured Gauss-Seidel: the set split into colours of constraints that share no
    /// point, solved colour by colour, vectorised over runs of consecutive points and split
    /// across threads when large (see [`crate::colour`]). Any topology; the same bits at
    /// any thread count.
    Coloured,
    /// Every chain and tree of links solved at once, each iteration a Newton step on all its
    /// multipliers. No loops (a ring of links is refused); inextensible at any mass ratio.
    Direct,
    /// Block Gauss-Seidel over a spanning forest: the links that reach each point from the
    /// nearest pinned point (a breadth-first forest) solved exactly as by
    /// [`Direct`](Solver::Direct), the loop-closing rest by colour, in every iteration; the
    /// parts of the set with no pin in insertion order. Any topology; a hanging cloth
    /// carries its weight to its pins through exact chains.
    Mesh,
}

/// Keeps track, as links are added, of whether the set is still a forest.
#[derive(Debug, Clone, Default)]
pub(crate) struct ForestCheck {
    parent: Vec<u32>,
}

impl ForestCheck {
    fn root(&mut self, mut i: u32) -> u32 {
        while self.parent[i as usize] != i {
            let up = self.parent[self.parent[i as usize] as usize];
            self.parent[i as usize] = up;
            i = up;
        }
        i
    }

    /// Whether the link `a`-`b` keeps the set free of loops; records it if so.
    pub fn admit(&mut self, a: u32, b: u32) -> Result<(), ConstraintError> {
        let need = a.max(b) as usize + 1;
        if self.parent.len() < need {
            let old = self.parent.len() as u32;
            self.parent.extend(old..need as u32);
        }
        let (ra, rb) = (self.root(a), self.root(b));
        if ra == rb {
            return Err(ConstraintError::ClosesLoop {
                a: a as usize,
                b: b as usize,
            });
        }
        self.parent[ra as usize] = rb;
        Ok(())
    }
}

/// A link in elimination order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct TreeLink {
    /// The constraint's index in the set.
    pub constraint: u32,
    /// Its points' local indices within the tree (its `a`, its `b`).
    pub ends: [u32; 2],
    /// The local index of the point its not-yet-eliminated neighbours share, or `u32::MAX`
    /// for the tree's last link.
    pub pivot: u32,
    /// Its place in the pivot point's star.
    pub pivot_at: u32,
}

/// The trees of a set: links in elimination order, and per point the links that meet there.
#[derive(Debug, Clone, Default)]
pub(crate) struct TreeLayout {
    pub links: Vec<TreeLink>,
    /// Tree `t` is `links[start[t]..start[t + 1]]`, its points `points[pstart[t]..pstart[t + 1]]`.
    pub start: Vec<u32>,
    pub points: Vec<u32>,
    pub pstart: Vec<u32>,
    /// Per local point (tree-major, as in `points`): the positions (within the tree's links)
    /// of the links that meet there, in elimination order, back to back.
    pub star: Vec<u32>,
    pub star_start: Vec<u32>,
    /// Where each local point's block of couplings starts in the scratch (`d * d` entries
    /// for a point where `d` links meet).
    pub block_start: Vec<u32>,
    /// Per tree: whether it is a chain, laid out end to end (link `q` and `q + 1` meet at
    /// link `q`'s pivot).
    pub path: Vec<bool>,
    /// Per chain, its points end to end (link `q` joins the `q`th and the `q + 1`th):
    /// tree `t`'s are `chain[chain_start[t]..chain_start[t + 1]]`, empty for a tree that
    /// branches.
    pub chain: Vec<u32>,
    pub chain_start: Vec<u32>,
    /// Per tree: whether it is a chain whose points and links are runs of consecutive
    /// indices in the same order, as a scene builder's rope is (the solver then reads them
    /// as slices).
    pub run: Vec<bool>,
    /// The chains in groups of up to [`CHAIN_LANES`], longest first, for solving side by
    /// side: each entry a tree index, `u32::MAX` for an empty lane.
    pub chain_groups: Vec<[u32; CHAIN_LANES]>,
}

/// How many chains the direct solver's chain kernel takes side by side. The Thomas
/// elimination of one chain is a serial run of divisions, each waiting on the last; four
/// independent chains in flight keep the divider busy instead (trees share no point, so
/// the order they are solved in changes nothing).
pub(crate) const CHAIN_LANES: usize = 4;

/// The links `a[k]`-`b[k]` at each point, in link order (CSR): point `p`'s are
/// `incident[start[p]..start[p + 1]]`, for every point up to the largest index named.
pub(crate) fn incidence(a: &[u32], b: &[u32]) -> (Vec<u32>, Vec<u32>) {
    let n_points = a
        .iter()
        .chain(b)
        .map(|&i| i as usize + 1)
        .max()
        .unwrap_or(0);
    let mut start = vec![0u32; n_points + 1];
    for (&i, &j) in a.iter().zip(b) {
        start[i as usize + 1] += 1;
        start[j as usize + 1] += 1;
    }
    for p in 0..n_points {
        start[p + 1] += start[p];
    }
    let mut fill = start.clone();
    let mut incident = vec![0u32; 2 * a.len()];
    for (k, (&i, &j)) in a.iter().zip(b).enumerate() {
        for p in [i as usize, j as usize] {
            incident[fill[p] as usize] = k as u32;
            fill[p] += 1;
        }
    }
    (start, incident)
}

/// Orders the links `a[k]`-`b[k]` (a forest, as [`ForestCheck`] guarantees) for elimination,
/// tree by tree, leaf first, deterministically.
pub(crate) fn layout(a: &[u32], b: &[u32]) -> TreeLayout {
    let (count, incident) = incidence(a, b);
    let n_points = count.len() - 1;
    let links_at = |p: usize| &incident[count[p] as usize..count[p + 1] as usize];

    let mut out = TreeLayout {
        start: vec![0],
        pstart: vec![0],
        chain_start: vec![0],
        ..Default::default()
    };
    let mut local = vec![u32::MAX; n_points];
    let mut seen = vec![false; a.len()];
    let mut degree: Vec<u32> = (0..n_points).map(|p| links_at(p).len() as u32).collect();
    let mut done = vec![false; a.len()];
    let mut position = vec![0u32; a.len()];
    let mut blocks = 0u32;
    for seed in 0..a.len() {
        if seen[seed] {
            continue;
        }
        // The tree's points, in the order a walk from the seed meets them.
        let mut stack = vec![seed as u32];
        seen[seed] = true;
        let mut tree_points = Vec::new();
        while let Some(k) = stack.pop() {
            for p in [a[k as usize] as usize, b[k as usize] as usize] {
                if local[p] == u32::MAX {
                    local[p] = tree_points.len() as u32;
                    tree_points.push(p as u32);
                    for &e in links_at(p) {
                        if !seen[e as usize] {
                            seen[e as usize] = true;
                            stack.push(e);
                        }
                    }
                }
            }
        }
        // Leaf-first elimination, leaves taken in the order the walk met their points. A
        // chain is peeled from its first leaf only, so its links come end to end.
        let tree_start = out.links.len();
        let path = tree_points.iter().all(|&p| degree[p as usize] <= 2);
        let mut queue: std::collections::VecDeque<u32> = tree_points
            .iter()
            .copied()
            .filter(|&p| degree[p as usize] == 1)
            .take(if path { 1 } else { usize::MAX })
            .collect();
        while let Some(v) = queue.pop_front() {
            let Some(&e) = links_at(v as usize).iter().find(|&&e| !done[e as usize]) else {
                continue; // both ends of the tree's last link were queued
            };
            done[e as usize] = true;
            let (i, j) = (a[e as usize], b[e as usize]);
            let u = if i == v { j } else { i };
            degree[v as usize] -= 1;
            degree[u as usize] -= 1;
            let pivot = if degree[u as usize] == 0 {
                u32::MAX
            } else {
                local[u as usize]
            };
            if degree[u as usize] == 1 {
                queue.push_back(u);
            }
            position[e as usize] = (out.links.len() - tree_start) as u32;
            out.links.push(TreeLink {
                constraint: e,
                ends: [local[i as usize], local[j as usize]],
                pivot,
                pivot_at: 0,
            });
        }
        // Stars and coupling blocks, per local point.
        for &p in &tree_points {
            let mut at: Vec<u32> = links_at(p as usize)
                .iter()
                .map(|&e| position[e as usize])
                .collect();
            at.sort_unstable();
            let d = at.len() as u32;
            out.star_start.push(out.star.len() as u32);
            out.block_start.push(blocks);
            blocks += d * d;
            out.star.extend(at);
        }
        // Where each link sits in its pivot's star.
        let first_star = out.star_start.len() - tree_points.len();
        for q in tree_start..out.links.len() {
            let pivot = out.links[q].pivot;
            if pivot != u32::MAX {
                let s = first_star + pivot as usize;
                let star = &out.star[out.star_start[s] as usize..];
                let me = (q - tree_start) as u32;
                out.links[q].pivot_at =
                    star.iter()
                        .position(|&x| x == me)
                        .expect("a link is in its pivot's star") as u32;
            }
        }
        if path {
            // End to end: link 0's free end, then each link's far end in turn.
            let tl = &out.links[tree_start..];
            let second = if tl.len() > 1 {
                tl[0].pivot
            } else {
                tl[0].ends[1]
            };
            let mut at = if tl[0].ends[0] == second {
                tl[0].ends[1]
            } else {
                tl[0].ends[0]
            };
            out.chain.push(tree_points[at as usize]);
            for l in tl {
                at = if l.ends[0] == at {
                    l.ends[1]
                } else {
                    l.ends[0]
                };
                out.chain.push(tree_points[at as usize]);
            }
        }
        let chain = &out.chain[*out.chain_start.last().unwrap_or(&0) as usize..];
        let tl = &out.links[tree_start..];
        let run = path
            && chain.windows(2).all(|p| p[1] == p[0] + 1)
            && tl
                .windows(2)
                .all(|l| l[1].constraint == l[0].constraint + 1);
        out.run.push(run);
        out.chain_start.push(out.chain.len() as u32);
        out.points.extend(tree_points);
        out.path.push(path);
        out.start.push(out.links.len() as u32);
        out.pstart.push(out.points.len() as u32);
    }
    out.star_start.push(out.star.len() as u32);
    out.block_start.push(blocks);
    let mut chains: Vec<u32> = (0..out.path.len() as u32)
        .filter(|&t| out.path[t as usize])
        .collect();
    chains.sort_by_key(|&t| std::cmp::Reverse(out.tree_links(t as usize).len()));
    let lanes = |group: &[u32]| {
        let mut lanes = [u32::MAX; CHAIN_LANES];
        lanes[..group.len()].copy_from_slice(group);
        lanes
    };
    for group in chains.chunks(CHAIN_LANES) {
        // Two chains or fewer go alone: copying them into rows and back, and carrying the
        // empty lanes, costs more than stepping the two side by side saves.
        if group.len() <= 2 {
            out.chain_groups.extend(group.iter().map(|&t| lanes(&[t])));
        } else {
            out.chain_groups.push(lanes(group));
        }
    }
    out
}

impl TreeLayout {
    /// Tree `t`'s links, in elimination order.
    pub fn tree_links(&self, t: usize) -> &[TreeLink] {
        &self.links[self.start[t] as usize..self.start[t + 1] as usize]
    }

    /// Tree `t`'s points, by local index.
    pub fn tree_points(&self, t: usize) -> &[u32] {
        &self.points[self.pstart[t] as usize..self.pstart[t + 1] as usize]
    }

    /// The star of local point `s` (counted over all trees, as in `points`): the positions
    /// of the links that meet there, and where its block of couplings starts.
    pub fn star(&self, s: usize) -> (&[u32], usize) {
        (
            &self.star[self.star_start[s] as usize..self.star_start[s + 1] as usize],
            self.block_start[s] as usize,
        )
    }

    /// Chain `t`'s points end to end (empty for a tree that branches).
    pub fn chain(&self, t: usize) -> &[u32] {
        &self.chain[self.chain_start[t] as usize..self.chain_start[t + 1] as usize]
    }

    /// How many coupling entries the scratch needs.
    pub fn blocks(&self) -> usize {
        *self.block_start.last().unwrap_or(&0) as usize
    }

    /// The largest number of links of one tree.
    pub fn max_links(&self) -> usize {
        self.start
            .windows(2)
            .map(|w| (w[1] - w[0]) as usize)
            .max()
            .unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forests_are_admitted_and_loops_refused() {
        let mut check = ForestCheck::default();
        check.admit(0, 1).unwrap();
        check.admit(2, 1).unwrap();
        check.admit(1, 7).unwrap(); // a branch is fine
        check.admit(5, 6).unwrap();
        assert_eq!(
            check.admit(0, 7),
            Err(ConstraintError::ClosesLoop { a: 0, b: 7 })
        );
        check.admit(6, 2).unwrap(); // joins two trees
    }

    #[test]
    fn layout_eliminates_leaf_first_with_no_fill() {
        // A star at point 1 (links to 0, 2, 7) plus a tail 7-8, and a separate link 5-6.
        let (a, b) = ([0u32, 2, 1, 7, 5], [1u32, 1, 7, 8, 6]);
        let l = layout(&a, &b);
        assert_eq!(l.start, vec![0, 4, 5]);
        // Every link but a tree's last has a pivot, and when a link is eliminated all its
        // later neighbours meet at that pivot.
        for t in 0..2 {
            let links = &l.links[l.start[t] as usize..l.start[t + 1] as usize];
            for (q, e) in links.iter().enumerate() {
                let later: Vec<&TreeLink> = links[q + 1..]
                    .iter()
                    .filter(|f| f.ends.iter().any(|p| e.ends.contains(p)))
                    .collect();
                if later.is_empty() {
                    continue;
                }
                assert!(
                    later.iter().all(|f| f.ends.contains(&e.pivot)),
                    "link {q} of tree {t}"
                );
            }
            assert_eq!(links.last().unwrap().pivot, u32::MAX);
        }
        // Point 1 has three links: a 3 x 3 block.
        let p1 = l.points.iter().position(|&p| p == 1).unwrap();
        let d = l.star_start[p1 + 1] - l.star_start[p1];
        assert_eq!(d, 3);
        assert_eq!(l.block_start[p1 + 1] - l.block_start[p1], 9);
    }
}
