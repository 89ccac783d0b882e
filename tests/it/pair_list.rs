//! The pruned ellipse pair list (docs/MODEL.md, "Broad phase"): pairs whose bodies grown by half
//! the skin are apart on the centre line are left out at a rebuild, and the next rebuild comes
//! when some boundary point has moved half a skin, counting the turn of the ellipse's tips.
//! Checked against brute force: after every 4th step of a fast-sheared packing every touching
//! pair is listed; and an ellipse turned in place beside a dropped neighbour gets it back before
//! they touch (this second test fails with the rotation term of the rebuild criterion removed —
//! checked; the first did not); and a pair 0.95 skin apart, pushed together, is listed from
//! the start (fails for a pruning margin below 0.475 skin — checked with 0.1 and 0.45; the
//! sheared-packing test passes even with 0.1, its pairs never approach at the worst rate).

use crate::common::*;
use arrest::core::geometry::Ellipse;
use arrest::core::geometry::narrow_phase::{PairWarmStart, contact_ellipses};
use arrest::core::{Drive, SystemState};

/// Every pair (i < j) the list's rule allows (particles of the same wall never pair), with
/// r = r_j − r_i through the minimum image.
fn candidate_pairs(s: &SystemState) -> impl Iterator<Item = (usize, usize, f64, f64)> + '_ {
    let [n, nb, _] = s.counts;
    let total = s.pose.len();
    let group = move |p: usize| (p >= n) as u8 + (p >= n + nb) as u8;
    (0..total).flat_map(move |i| (i + 1..total).map(move |j| (i, j))).filter_map(move |(i, j)| {
        if group(i) == group(j) && group(i) != 0 {
            return None;
        }
        let mut rx = s.pose[j].x - s.pose[i].x;
        rx -= s.lx * (rx / s.lx).round();
        Some((i, j, rx, s.pose[j].y - s.pose[i].y))
    })
}

/// The pairs (i < j) that touch in `s`, by brute force.
fn touching_pairs(s: &SystemState) -> Vec<(u32, u32)> {
    let body = |p: usize| {
        let q = &s.pose[p];
        Ellipse::with_direction(q.x, q.y, s.a[p], s.b[p], q.cos, q.sin)
    };
    candidate_pairs(s)
        .filter(|&(i, j, rx, ry)| {
            let (bi, bj) = (body(i), body(j));
            let reach = bi.a + bj.a;
            rx * rx + ry * ry < reach * reach
                && contact_ellipses(&bi, &bj, rx, ry, PairWarmStart::COLD).1.is_some()
        })
        .map(|(i, j, _, _)| (i as u32, j as u32))
        .collect()
}

#[test]
fn the_pruned_pair_list_holds_every_touching_pair() {
    let mut s = prepared_packing(80, 3.0, 0.0, 1e3, 3);
    // A wide skin (rebuilds are rare, so particles turn a lot in between) and a fast drive.
    let mut p = s.params().clone();
    p.skin = 0.4;
    s.set_params(p).unwrap();
    s.set_drive(Drive::Oscillatory { strain_amplitude: 1.0, viscous_number: 0.3 }).unwrap();
    let (mut checked, mut pruned_somewhere) = (0, false);
    for step in 0..4000 {
        s.step().unwrap();
        if step % 4 != 0 {
            continue;
        }
        let state = s.to_state();
        let listed: std::collections::HashSet<(u32, u32)> =
            state.pairs.iter().map(|&(i, j, _)| (i, j)).collect();
        let touching = touching_pairs(&state);
        for pair in &touching {
            assert!(listed.contains(pair), "step {step}: touching pair {pair:?} not listed");
        }
        checked += touching.len();
        // The list is pruned: fewer pairs than bounding circles within the skin.
        let bounding = bounding_pairs(&state, state.params.skin);
        pruned_somewhere |= state.pairs.len() < bounding * 9 / 10;
    }
    assert!(s.counters().rebuilds >= 3, "{} rebuilds: too few to test", s.counters().rebuilds);
    assert!(checked > 10_000, "only {checked} contacts checked");
    assert!(pruned_somewhere, "the list was never pruned");
}

/// Pairs whose bounding circles come within `skin` (the unpruned list's size).
fn bounding_pairs(s: &SystemState, skin: f64) -> usize {
    candidate_pairs(s)
        .filter(|&(i, j, rx, ry)| {
            let reach = s.a[i] + s.a[j] + skin;
            rx * rx + ry * ry < reach * reach
        })
        .count()
}

/// An ellipse turned in place (a torque, no force: it does not translate) by a neighbour that
/// the list dropped: its tips sweep a·Δθ, and the rotation part of the rebuild criterion must
/// bring the pair back before they touch.
#[test]
fn a_turning_ellipse_brings_a_dropped_neighbour_back_before_touching() {
    use arrest::core::Dof;
    let (a, alpha) = (0.9, 3.0);
    let b = a / alpha;
    let mut p = params(alpha, 1e3, 0.0, 0.1);
    p.skin = 0.25;
    let gap = 0.3; // wider than the skin: the pair is dropped, its bounding circles overlap
    let particles =
        [ellipse(5.0, 5.0, 0.0, a, alpha), ellipse(5.0, 5.0 + 2.0 * b + gap, 0.0, a, alpha)];
    let mut s = free_system(p, 20.0, &particles, Drive::None);
    assert!(s.to_state().pairs.is_empty(), "the pair should start dropped");
    s.set_external_force(Some(vec![Dof { x: 0.0, y: 0.0, theta: 0.05 }, Dof::default()])).unwrap();
    let mut touched = false;
    while s.positions()[0].theta < 1.2 {
        s.step().unwrap();
        let state = s.to_state();
        if !touching_pairs(&state).is_empty() {
            touched = true;
            assert_eq!(
                state.pairs.len(),
                1,
                "θ = {}: touching but not listed",
                s.positions()[0].theta
            );
        }
    }
    assert!(touched, "the tips never reached the neighbour");
}

/// Two ellipses side by side pushed straight at each other: a pair whose surfaces are 0.95 skin
/// apart must be listed (the grown bodies overlap), because both move by less than half a skin
/// — no rebuild — before they touch. Fails for any pruning margin below 0.475 skin per body
/// (checked with 0.1 skin: the pair is dropped and touches unlisted).
#[test]
fn a_pair_within_the_skin_stays_listed_until_it_touches() {
    use arrest::core::Dof;
    let (a, alpha) = (0.9, 3.0);
    let b = a / alpha;
    let mut p = params(alpha, 1e3, 0.0, 0.1);
    p.skin = 0.25;
    let gap = 0.95 * p.skin;
    let particles =
        [ellipse(5.0, 5.0, 0.0, a, alpha), ellipse(5.0, 5.0 + 2.0 * b + gap, 0.0, a, alpha)];
    let mut s = free_system(p, 20.0, &particles, Drive::None);
    assert_eq!(s.to_state().pairs.len(), 1, "a pair within the skin must start listed");
    let push = |f: f64| Dof { x: 0.0, y: f, theta: 0.0 };
    s.set_external_force(Some(vec![push(0.5), push(-0.5)])).unwrap();
    let rebuilds = s.counters().rebuilds;
    let mut touched = false;
    for _ in 0..20_000 {
        s.step().unwrap();
        let state = s.to_state();
        if !touching_pairs(&state).is_empty() {
            touched = true;
            assert_eq!(state.pairs.len(), 1, "touching but not listed");
            break;
        }
    }
    assert!(touched, "the ellipses never touched");
    assert_eq!(s.counters().rebuilds, rebuilds, "no rebuild before touching (each moved < skin/2)");
}
