//! The mesh solver: block Gauss-Seidel over a spanning forest, for link sets with loops.
//!
//! # Why a mesh needs its own solver
//!
//! A chain or a tree is solved exactly by the direct solver ([`crate::chain`]). A cloth is
//! neither: its links close loops. Solved one link at a time (Gauss-Seidel, in insertion
//! order or by colour), a correction crosses a cloth one link per sweep, so a curtain 127
//! links tall holds its weight only after many sweeps, and at a game's budget it sags like
//! rubber.
//!
//! The mesh solver splits the links in two blocks:
//!
//! 1. a **spanning forest** grown breadth first from the pinned points: every point is
//!    reached from its nearest pin by a shortest path of links, and those paths are the
//!    forest. A curtain pinned along its top row gets its columns; one pinned at two
//!    corners, shortest paths fanning out from the corners. The forest is solved exactly,
//!    every iteration, by the direct solver: the load reaches the pins through links that
//!    hold.
//! 2. the **other links**, the ones that close loops (a curtain's rows), solved by colour:
//!    vectorised, and split across threads when there are many.
//!
//! A part of the set that holds no pin (a free blob, a block sliding on the ground) has
//! no load to carry to a pin, and is solved in insertion order as
//! [`Solver::GaussSeidel`](crate::Solver::GaussSeidel) solves it; several such parts (a
//! scene's blobs) are swept four side by side, a link of each in turn, which overlaps their
//! chains of dependent projections and, as they share no point, gives the same bits (the
//! demo's two blobs: 38-39 µs a step against 42-43). Both other treatments were
//! measured on such parts and rejected: a forest grown from its first point keeps a blob
//! resting on the ground rolling at 2 cm/s after 4 s, its one loop-closing link corrected
//! apart from the rest
//! (`a_blob_comes_to_rest_on_every_shape_kind_without_sinking_in`), and colour order lets a
//! block of linked points creep down an incline its static friction holds in insertion
//! order: 1.19 m at 2 x 1 and 2.4 mm at 8 x 4 (0.026 mm at 8 x 2), where insertion order
//! creeps at most 0.43 mm at any of 2-32 substeps and 1-4 iterations
//! (`a_block_on_an_incline_holds_at_every_substep_and_iteration_count`).
//!
//! Each iteration solves the forest, then the other links. The other order (the forest
//! last, so that it holds exactly at the end of every iteration) was measured too: on a
//! swinging 128 x 128 curtain it stretched more at every substep count below 8 (strain
//! 1.1e-3 against 6.1e-4 at 4 x 1), and it let a block of linked points creep down an
//! incline its friction should hold (`a_block_on_an_incline_stays_put_while_static_friction_holds`,
//! measured while a contact turned kinetic the substep after it first broke away),
//! because the contacts that follow the links then saw the forest's whole correction
//! each iteration. The forest is grown again after a structural edit, and when the set's
//! pins change (checked once a substep, by a count and a hash of which points are pinned).
//!
//! # Why one Gauss-Seidel iteration can diverge, and this solver does not
//!
//! Verlet feeds each substep's correction back as velocity. Near rest, write `c_n` for the
//! links' violations after substep `n` and `M` for what one solver iteration does to a
//! violation (linearised: `c -> M c`). The prediction carries the last substep's motion
//! forward, `c* = 2 c_n - c_(n-1)`, and the solver maps it to `c_(n+1) = M c*`. So each
//! eigenvalue `mu` of `M` gives a mode with `z^2 - 2 mu z + mu = 0`, which is stable
//! (both roots inside the unit circle) only for `2 |mu| |1 - mu| < 1 - |mu|^2`: on the
//! real line, for `-1/3 < mu < 1`. A solver that merely converges (`|mu| < 1`) is not
//! enough.
//!
//! Gauss-Seidel on a chain or a tree, in any order, has real eigenvalues in [0, 1) (its
//! matrix is *consistently ordered*: it has no cycles), and so has two-block Gauss-Seidel
//! with each block solved exactly. On a graph with cycles, one sweep in insertion order can
//! have complex eigenvalues outside that region, and which it has depends on the order: a
//! curtain released from a sheared start, 128 x 128 points, its links added point by point
//! (right, then down), swept forward once per substep, reaches a strain of 9e20 in 2 s at
//! two substeps (`one_forward_sweep_a_substep_diverges_on_a_swinging_curtain_and_the_default_does_not`
//! in `tests/mesh.rs` drives it so by hand); with every row of links added before every
//! column, the same curtain at 2 x 1 stays bounded (strain 8). A second
//! iteration squares the eigenvalues and brings the ones seen here back inside, which is
//! why the curtain at two iterations does not diverge.
//!
//! The cause is the one direction of the sweep, so that is what a set solved in insertion
//! order changes when its links close a loop and the substep has one iteration: it sweeps
//! forward and then back. The symmetric sweep's operator for the links' linearised system
//! `L + D + U` (symmetric positive definite) is the symmetric Gauss-Seidel operator
//! `(D + U)^-1 L (D + L)^-1 U`, with eigenvalues real and in [0, 1): inside the region,
//! whatever the order. It costs a second sweep, what a second iteration costs, and the
//! swinging curtain at 2 x 1 stays at a strain of 8 where the forward sweep alone
//! overflowed (`one_forward_sweep_a_substep_diverges_on_a_swinging_curtain_and_the_default_does_not`).
//! Chains and trees, and substeps of two or more iterations, keep one forward sweep per
//! iteration. Alternating the direction at every iteration was measured too: it let a
//! block of linked points creep 1.17 m down an incline its friction holds, while a contact
//! turned kinetic the substep after it first broke away; with friction as it is now
//! (`verlet_collide::SLIP_LENGTH`) the block holds
//! either way, but a free blob with friction on a floor still rolls (21 cm/s against 37
//! undamped at 8 x 2), so the sweeps keep one direction until that is understood. The
//! parts of a mesh set with no pin are swept the same way.
//!
//! The mesh solver is stable at one iteration because its forest block is solved exactly
//! and carries the load, so the loop-closing links see small, nearly uncoupled
//! corrections.

/// Where the mesh solver puts a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Block {
    /// In the spanning forest grown from the pins: solved exactly.
    Forest,
    /// Closing a loop of a part of the set that holds a pin: solved by colour.
    Loop,
    /// In a part of the set with no pin: solved in insertion order.
    Free,
}

/// Sorts the links `a[k]`-`b[k]` into blocks: a breadth-first spanning forest grown from
/// every pinned point at once (in index order), the links that close its loops, and the
/// links of the parts of the set that hold no pin. A link between two pinned points is a
/// loop link (the solver skips it). Returns the blocks and the set's points in index order.
pub(crate) fn blocks(
    a: &[u32],
    b: &[u32],
    pinned: impl Fn(usize) -> bool,
) -> (Vec<Block>, Vec<u32>) {
    let (start, incident) = crate::chain::incidence(a, b);
    let n_points = start.len() - 1;
    let nodes: Vec<u32> = (0..n_points as u32)
        .filter(|&p| start[p as usize + 1] > start[p as usize])
        .collect();

    let mut reached = vec![false; n_points];
    let mut block = vec![Block::Loop; a.len()];
    let mut queue: Vec<u32> = nodes
        .iter()
        .copied()
        .filter(|&p| pinned(p as usize))
        .collect();
    for &p in &queue {
        reached[p as usize] = true;
    }
    let mut head = 0;
    while let Some(&u) = queue.get(head) {
        head += 1;
        let u = u as usize;
        for &e in &incident[start[u] as usize..start[u + 1] as usize] {
            let v = if a[e as usize] as usize == u {
                b[e as usize]
            } else {
                a[e as usize]
            };
            if !reached[v as usize] {
                reached[v as usize] = true;
                block[e as usize] = Block::Forest;
                queue.push(v);
            }
        }
    }
    // A link the search from the pins never reached lies in a part with no pin.
    for (k, bk) in block.iter_mut().enumerate() {
        if !reached[a[k] as usize] {
            *bk = Block::Free;
        }
    }
    (block, nodes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_curtain_pinned_along_its_top_gets_its_columns() {
        // 4 x 3 points, row-major, top row pinned; rows then columns of links.
        let (w, h) = (4u32, 3u32);
        let id = |c: u32, r: u32| r * w + c;
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for r in 0..h {
            for c in 0..w - 1 {
                a.push(id(c, r));
                b.push(id(c + 1, r));
            }
        }
        for r in 0..h - 1 {
            for c in 0..w {
                a.push(id(c, r));
                b.push(id(c, r + 1));
            }
        }
        let (blocks, nodes) = blocks(&a, &b, |p| p < w as usize);
        assert_eq!(nodes.len(), 12);
        for k in 0..a.len() {
            let vertical = b[k] == a[k] + w;
            let expected = if vertical { Block::Forest } else { Block::Loop };
            assert_eq!(blocks[k], expected, "link {k}: {}-{}", a[k], b[k]);
        }
    }

    #[test]
    fn a_part_without_a_pin_is_free() {
        // A ring of 4 with no pin, and a pinned square of 4 beside it.
        let a = [0u32, 1, 2, 3, 4, 5, 6, 7];
        let b = [1u32, 2, 3, 0, 5, 6, 7, 4];
        let (blocks, _) = blocks(&a, &b, |p| p == 4);
        assert!(blocks[..4].iter().all(|&k| k == Block::Free));
        let forest = blocks[4..].iter().filter(|&&k| k == Block::Forest).count();
        assert_eq!(forest, 3, "{blocks:?}");
    }

    #[test]
    fn links_between_pins_stay_out_of_the_forest() {
        let (a, b) = ([0u32, 1], [1u32, 2]);
        let (blocks, _) = blocks(&a, &b, |p| p < 2);
        assert_eq!(blocks, vec![Block::Loop, Block::Forest]);
    }
}
