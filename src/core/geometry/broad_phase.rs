//! Broad phase: a cell list on bounding circles (radius a_i) builds a Verlet pair list with a
//! skin, rebuilt only when some particle's boundary may have moved more than half the skin since
//! the last build (docs/MODEL.md, "Broad phase"). For ellipses the step pipeline then drops the
//! pairs that are apart on the centre line by more than the skin ([`PairList::retain`]).
//!
//! The domain is periodic in x with length L_x; each listed pair stores the x shift (0 or ±L_x)
//! to add to x_j for the minimum image, valid until the next rebuild (positions are wrapped into
//! [0, L_x) only at rebuilds, so the shift stays exact in between). The list is sorted by (i, j)
//! with i < j, so it is canonical: it does not depend on cell layout or thread count.
//!
//! The build also fills a per-particle incidence list (CSR): for particle p, the pairs that
//! contain it, in increasing pair order. Forces are reduced by gathering over it, which gives a
//! summation order independent of how the pair pass was split over threads.

/// Particle groups: pairs within the same rigid wall are never listed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    /// A free particle.
    Mobile,
    /// A particle of the bottom wall.
    BottomWall,
    /// A particle of the top wall.
    TopWall,
}

/// The Verlet pair list and its incidence list.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairList {
    /// First particle of each pair (i < j).
    pub i: Vec<u32>,
    /// Second particle of each pair.
    pub j: Vec<u32>,
    /// x shift to add to x_j for the minimum image (0 or ±L_x).
    pub shift: Vec<f64>,
    /// CSR offsets into `incidence`, one per particle plus one.
    pub incidence_offsets: Vec<u32>,
    /// Entries `2·pair + side`, side 0 if the particle is the pair's i, 1 if it is j.
    pub incidence: Vec<u32>,
}

impl PairList {
    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.i.len()
    }

    /// Whether there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }

    /// Keep only the pairs for which `keep(i, j, shift)` holds (order preserved) and rebuild
    /// the incidence of the n particles.
    pub fn retain(&mut self, n: usize, mut keep: impl FnMut(usize, usize, f64) -> bool) {
        let mut w = 0;
        for k in 0..self.len() {
            if keep(self.i[k] as usize, self.j[k] as usize, self.shift[k]) {
                self.i[w] = self.i[k];
                self.j[w] = self.j[k];
                self.shift[w] = self.shift[k];
                w += 1;
            }
        }
        self.i.truncate(w);
        self.j.truncate(w);
        self.shift.truncate(w);
        build_incidence(n, self);
    }

    /// The incidence entries of particle p.
    #[inline]
    pub fn incident(&self, p: usize) -> &[u32] {
        let lo = self.incidence_offsets[p] as usize;
        let hi = self.incidence_offsets[p + 1] as usize;
        &self.incidence[lo..hi]
    }

    /// [`PairList::incident`] of the `count` particles from `first` on, in order, their offsets
    /// read as one slice (one bounds check for all: the particle pass's groups).
    #[inline(always)]
    pub fn incident_run(&self, first: usize, count: usize) -> impl Iterator<Item = &[u32]> {
        let offsets = &self.incidence_offsets[first..first + count + 1];
        offsets.windows(2).map(|w| &self.incidence[w[0] as usize..w[1] as usize])
    }
}

/// Reusable scratch memory for building pair lists.
#[derive(Clone, Debug, Default)]
pub struct CellList {
    head: Vec<u32>,
    next: Vec<u32>,
    keys: Vec<(u64, f64)>,
}

const EMPTY: u32 = u32::MAX;

impl CellList {
    /// Build the pair list of all pairs whose bounding circles come within `skin` of each other:
    /// |r_j + shift − r_i| < a_i + a_j + skin. Positions x must lie in [0, lx).
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &mut self,
        x: &[f64],
        y: &[f64],
        radius: &[f64],
        group: &[Group],
        lx: f64,
        skin: f64,
        out: &mut PairList,
    ) {
        let n = x.len();
        out.i.clear();
        out.j.clear();
        out.shift.clear();
        self.keys.clear();
        if n == 0 {
            out.incidence_offsets.clear();
            out.incidence_offsets.push(0);
            out.incidence.clear();
            return;
        }
        let r_max = radius.iter().cloned().fold(0.0, f64::max);
        let cell = 2.0 * r_max + skin;
        let (y_min, y_max) =
            y.iter().fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        let ncx = (lx / cell).floor() as usize;
        let ncy = (((y_max - y_min) / cell).floor() as usize + 1).max(1);
        let half = 0.5 * lx;
        let consider = |p: usize, q: usize, keys: &mut Vec<(u64, f64)>| {
            let (a, b) = if p < q { (p, q) } else { (q, p) };
            let (ga, gb) = (group[a], group[b]);
            if ga == gb && ga != Group::Mobile {
                return;
            }
            let mut dx = x[b] - x[a];
            let shift = if dx > half {
                -lx
            } else if dx < -half {
                lx
            } else {
                0.0
            };
            dx += shift;
            let dy = y[b] - y[a];
            let reach = radius[a] + radius[b] + skin;
            if dx * dx + dy * dy < reach * reach {
                keys.push((((a as u64) << 32) | b as u64, shift));
            }
        };
        if ncx < 3 || n < 16 {
            // Too few cells for a 3×3 stencil without double counting: all pairs.
            for p in 0..n {
                for q in p + 1..n {
                    consider(p, q, &mut self.keys);
                }
            }
        } else {
            let ncells = ncx * ncy;
            self.head.clear();
            self.head.resize(ncells, EMPTY);
            self.next.clear();
            self.next.resize(n, EMPTY);
            let cell_of = |p: usize| {
                let cx = ((x[p] / lx * ncx as f64) as usize).min(ncx - 1);
                let cy = (((y[p] - y_min) / cell) as usize).min(ncy - 1);
                (cx, cy)
            };
            // Insert in reverse so that each cell's chain runs in increasing particle order.
            for p in (0..n).rev() {
                let (cx, cy) = cell_of(p);
                let c = cy * ncx + cx;
                self.next[p] = self.head[c];
                self.head[c] = p as u32;
            }
            for p in 0..n {
                let (cx, cy) = cell_of(p);
                for dy in -1i64..=1 {
                    let ny = cy as i64 + dy;
                    if ny < 0 || ny >= ncy as i64 {
                        continue;
                    }
                    for dx in -1i64..=1 {
                        let nx = (cx as i64 + dx).rem_euclid(ncx as i64) as usize;
                        let mut q = self.head[ny as usize * ncx + nx];
                        while q != EMPTY {
                            if (q as usize) > p {
                                consider(p, q as usize, &mut self.keys);
                            }
                            q = self.next[q as usize];
                        }
                    }
                }
            }
        }
        self.keys.sort_unstable_by_key(|k| k.0);
        for &(key, shift) in &self.keys {
            out.i.push((key >> 32) as u32);
            out.j.push((key & 0xFFFF_FFFF) as u32);
            out.shift.push(shift);
        }
        build_incidence(n, out);
    }
}

/// Fill the incidence CSR of `list` for n particles.
pub fn build_incidence(n: usize, list: &mut PairList) {
    let offsets = &mut list.incidence_offsets;
    offsets.clear();
    offsets.resize(n + 1, 0);
    for k in 0..list.i.len() {
        offsets[list.i[k] as usize + 1] += 1;
        offsets[list.j[k] as usize + 1] += 1;
    }
    for p in 0..n {
        offsets[p + 1] += offsets[p];
    }
    list.incidence.clear();
    list.incidence.resize(offsets[n] as usize, 0);
    let mut fill: Vec<u32> = offsets[..n].to_vec();
    for k in 0..list.i.len() {
        let i = list.i[k] as usize;
        let j = list.j[k] as usize;
        list.incidence[fill[i] as usize] = 2 * k as u32;
        fill[i] += 1;
        list.incidence[fill[j] as usize] = 2 * k as u32 + 1;
        fill[j] += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::rng::Rng;

    #[test]
    fn cell_list_matches_all_pairs() {
        let mut rng = Rng::new(3);
        let n = 400;
        let lx = 20.0;
        let x: Vec<f64> = (0..n).map(|_| rng.range(0.0, lx)).collect();
        let y: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 17.0)).collect();
        let r: Vec<f64> = (0..n).map(|_| rng.range(0.2, 0.8)).collect();
        let g: Vec<Group> = (0..n)
            .map(|k| match k % 7 {
                0 => Group::BottomWall,
                1 => Group::TopWall,
                _ => Group::Mobile,
            })
            .collect();
        let mut cells = CellList::default();
        let mut list = PairList::default();
        cells.build(&x, &y, &r, &g, lx, 0.3, &mut list);
        // Reference: brute force over all pairs.
        let mut expect = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                if g[a] == g[b] && g[a] != Group::Mobile {
                    continue;
                }
                let mut dx = x[b] - x[a];
                dx -= lx * (dx / lx).round();
                let dy = y[b] - y[a];
                if (dx * dx + dy * dy).sqrt() < r[a] + r[b] + 0.3 {
                    expect.push((a as u32, b as u32));
                }
            }
        }
        let got: Vec<(u32, u32)> = list.i.iter().cloned().zip(list.j.iter().cloned()).collect();
        assert_eq!(got, expect);
        // Incidence: each pair appears twice, in increasing order per particle.
        for p in 0..n {
            let inc = list.incident(p);
            assert!(inc.windows(2).all(|w| w[0] < w[1]));
            for &e in inc {
                let k = (e >> 1) as usize;
                let side = e & 1;
                assert_eq!(if side == 0 { list.i[k] } else { list.j[k] } as usize, p);
            }
        }
        assert_eq!(list.incidence.len(), 2 * list.len());
    }
}
