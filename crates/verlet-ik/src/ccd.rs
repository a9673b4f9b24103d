//! Cyclic coordinate descent: one joint at a time, from the tip back to the root.
//!
//! One CCD iteration (a sweep) visits the joints from the one next to the tip back to the
//! root. At each joint (the pivot) it asks for the signed angle from `tip - pivot` to
//! `target - pivot`, `atan2(cross, dot)`: the turn that would put the tip on the line from
//! the pivot to the target. The joint's weight and limits decide how much of it is taken
//! (the rule in [`joint`](crate::joint)), and everything beyond the pivot turns rigidly by that
//! much.
//!
//! Turning the tail rigidly keeps every segment at its length and leaves every other
//! joint's angle as it was (both its segments turn together), so a joint clamped onto its
//! limit stays there for the rest of the sweep, and a sweep ends with every limit held.
//!
//! CCD favours the joints near the tip (they are visited first with the whole error in
//! front of them), which curls chains; lowering the tip joints' weights spreads the bend.
//! Its degenerate cases stay finite: `atan2(0, 0)` is 0, so a tip or target on a pivot
//! turns nothing, and a target straight behind a pivot gives a half turn.
//!
//! A free joint of weight 1 takes the whole turn, so it needs the turn's cosine and sine,
//! not its angle: `(dot, cross) / |(dot, cross)|`. That skips an `atan2`, a `cos` and a
//! `sin` per joint (the `arm 8` scene of `cargo bench --bench step` spent a third of its
//! step in them).

use verlet_core::math::{cross, signed_angle};

use crate::joint::wrap;
use crate::pose::Pose;

/// One sweep over `pose`, tip to root.
pub(crate) fn iterate(pose: &mut Pose<'_>) {
    let tip = pose.len() - 1;
    for j in (0..tip).rev() {
        let pivot = pose.points[j];
        let (from, to) = (pose.points[tip] - pivot, pose.target - pivot);
        let joint = pose.joints[j];
        if joint.is_free() && joint.weight == 1.0 {
            // The whole turn is taken: its cosine and sine come straight from the dot and
            // cross products, without going through the angle. Only when their length is
            // zero or out of range does the angle path below decide.
            let (dot, sin) = (from.dot(&to), cross(from, to));
            let r = (dot * dot + sin * sin).sqrt();
            if r.is_normal() {
                if sin != 0.0 || dot < 0.0 {
                    pose.turn_beyond_by(j, dot / r, sin / r);
                }
                continue;
            }
        }
        let ask = signed_angle(from, to);
        let turn = if joint.is_free() {
            joint.weight * ask
        } else {
            let now = pose.angle(j);
            joint.turn(now, wrap(now + ask))
        };
        if turn != 0.0 {
            pose.turn_beyond(j, turn);
        }
    }
}
