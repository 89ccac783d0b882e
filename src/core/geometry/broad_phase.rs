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
//! The build also fills a per-particle incidence: for particle p, the pairs in which it is the
//! second particle (a CSR list) and the run of pairs in which it is the first (a range of the
//! sorted list). Together they are p's pairs in increasing pair order, since every pair (i, p)
//! has i < p and so comes before the pairs (p, j). Forces are reduced by gathering over them,
//! which gives a summation order independent of how the pair pass was split over threads.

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
    /// The pairs (p, ·) of particle p are `first_offsets[p]..first_offsets[p + 1]` (the list
    /// is sorted by i); one entry per particle plus one.
    pub first_offsets: Vec<u32>,
    /// CSR offsets into `second`, one per particle plus one.
    pub second_offsets: Vec<u32>,
    /// The pairs (·, p) of each particle p, in increasing order.
    pub second: Vec<u32>,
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

    /// The pairs (·, p) in which particle p is the second particle, in increasing order: they
    /// all come before the pairs of [`PairList::as_first`].
    #[inline]
    pub fn as_second(&self, p: usize) -> &[u32] {
        let lo = self.second_offsets[p] as usize;
        let hi = self.second_offsets[p + 1] as usize;
        &self.second[lo..hi]
    }

    /// The pairs (p, ·) in which particle p is the first particle: a run of the list.
    #[inline]
    pub fn as_first(&self, p: usize) -> std::ops::Range<usize> {
        self.first_offsets[p] as usize..self.first_offsets[p + 1] as usize
    }

    /// [`PairList::as_second`] and [`PairList::as_first`] of the `count` particles from `first`
    /// on, in order, their offsets read as two slices (two bounds checks for all: the particle
    /// pass's groups).
    #[inline(always)]
    pub fn incidence_run(
        &self,
        first: usize,
        count: usize,
    ) -> impl Iterator<Item = (&[u32], std::ops::Range<usize>)> {
        let second = &self.second_offsets[first..first + count + 1];
        let firsts = &self.first_offsets[first..first + count + 1];
        second.windows(2).zip(firsts.windows(2)).map(|(s, f)| {
            (&self.second[s[0] as usize..s[1] as usize], f[0] as usize..f[1] as usize)
        })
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
            build_incidence(0, out);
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

/// Fill the incidence of `list` for n particles: the run of pairs (p, ·) and the CSR list of
/// pairs (·, p) of each particle p. The list must be sorted by i (it is, by (i, j)).
pub fn build_incidence(n: usize, list: &mut PairList) {
    // The gather's runs of pairs (p, ·) are wrong for an unsorted list; the builders sort and
    // `System::from_state` refuses a file's unsorted list, so this guards internal callers at
    // the cost of one pass over i per rebuild.
    assert!(list.i.windows(2).all(|w| w[0] <= w[1]), "pair list not sorted by i");
    let first = &mut list.first_offsets;
    first.clear();
    first.resize(n + 1, 0);
    let second = &mut list.second_offsets;
    second.clear();
    second.resize(n + 1, 0);
    for k in 0..list.i.len() {
        first[list.i[k] as usize + 1] += 1;
        second[list.j[k] as usize + 1] += 1;
    }
    for p in 0..n {
        first[p + 1] += first[p];
        second[p + 1] += second[p];
    }
    list.second.clear();
    list.second.resize(second[n] as usize, 0);
    let mut fill: Vec<u32> = second[..n].to_vec();
    for k in 0..list.j.len() {
        let j = list.j[k] as usize;
        list.second[fill[j] as usize] = k as u32;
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
        // Incidence: each particle's pairs as the second particle, then as the first, are all
        // its pairs, in increasing order.
        let mut seen = 0;
        for p in 0..n {
            let second = list.as_second(p);
            let first = list.as_first(p);
            let all: Vec<usize> = second.iter().map(|&k| k as usize).chain(first.clone()).collect();
            assert!(all.windows(2).all(|w| w[0] < w[1]), "particle {p}: {all:?}");
            second.iter().for_each(|&k| assert_eq!(list.j[k as usize] as usize, p));
            first.clone().for_each(|k| assert_eq!(list.i[k] as usize, p));
            let expect =
                (0..list.len()).filter(|&k| list.i[k] as usize == p || list.j[k] as usize == p);
            assert_eq!(all, expect.collect::<Vec<_>>());
            seen += all.len();
        }
        assert_eq!(seen, 2 * list.len());
    }
}
