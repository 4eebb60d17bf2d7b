//! Partial rebuild of the Verlet list: only the pairs of the spheres that moved are scanned
//! again (performance issue: the discharge rebuilds every 11 steps, and at each of those
//! rebuilds 5–8% of the spheres had moved more than a quarter skin).
//!
//! The invariant, with s the skin and x_ref,i the *reference position* of sphere i (where it
//! was when its pairs were last scanned; `pos_at_build`): the list holds every pair with
//!
//!   |x_ref,i − x_ref,j| < r_i + r_j + s,
//!
//! and a rebuild is due as soon as some sphere is more than s/2 from its own reference (with
//! per-sphere allowances a_i, `engine::neighbour`: s/2 becomes a_i, and s in the pair's
//! cut-off a_i + a_j; the argument is the same). Between
//! rebuilds every pair that overlaps is therefore listed (a pair not listed is apart):
//! |x_i − x_j| ≥ |x_ref,i − x_ref,j| − |x_i − x_ref,i| − |x_j − x_ref,j| ≥ r_i + r_j.
//! A full rebuild ([`NeighbourList::rebuild_filtered`]) sets every reference to the present
//! position. A partial one resets only the *movers*, the spheres more than [`MOVER_DISTANCE`]
//! skins from their reference, and scans only the pairs with a mover; a pair of two
//! non-movers is listed by the invariant exactly when it was listed before, since neither
//! reference changed. So the list holds the same kind of pairs either way: exact, not an
//! approximation. It is this engine's own scheme: the displacement criterion of the Verlet
//! list (Verlet 1967, Phys. Rev. 159, 98) with the reference kept per sphere instead of reset
//! for all at once.
//!
//! The particles are not re-sorted by cell (their order stays; discharged ones are dropped,
//! which keeps every row sorted), so memory locality decays with each partial rebuild: every
//! [`MAX_PARTIALS`]-th rebuild, and every one where more than a quarter of the spheres moved,
//! is a full one. Only unfiltered lists (no clumps, no pair-excluding bonds) are rebuilt in
//! part. Results move by round-off against full rebuilds only (the force sums' order follows
//! the particle order and the rows).

use super::kernel::PairKernel;
use super::neighbour::{
    allowance, empty_rows, push_row_vector, scan_radii, CellGrid, NeighbourList,
};
use super::particles::Particles;
use super::team::Team;
use glam::DVec3;

/// A sphere more than this many times twice its allowance from its reference is a mover (its
/// pairs are scanned again): for an allowance of s/2, a quarter skin; a non-mover can go on
/// until it reaches its allowance.
pub const MOVER_DISTANCE: f64 = 0.25;

/// At most this many partial rebuilds in a row; then a full one re-sorts the particles.
pub const MAX_PARTIALS: u32 = 16;

/// Reusable buffers of the partial rebuild.
#[derive(Debug, Default)]
pub struct PartialScratch {
    /// Mover flag per particle, indexed as before the rebuild.
    moved: Vec<bool>,
    /// Index after the rebuild of each particle before it (`u32::MAX`: dropped).
    new_of_old: Vec<u32>,
    /// Particles sorted by cell (the grid's `start` indexes it).
    by_cell: Vec<u32>,
    /// The radii in the order of `by_cell`, for the vector distance test (filled only for it;
    /// the references' x, y, z in that order go to the full rebuild's copy, `soa`).
    sorted_radius: Vec<f64>,
    all_kept: Vec<bool>,
    /// Mover flag per particle, indexed as after the rebuild.
    moved_new: Vec<bool>,
    /// The movers' scan of the first and the second range of particles (on two threads).
    scans: [MoverRows; 2],
    extra_start: Vec<u32>,
    extra: Vec<u32>,
    /// Partial rebuilds since the last full one.
    pub since_full: u32,
    /// Partial rebuilds in all.
    pub count: u64,
}

/// What the movers' scan of a range of particles finds.
#[derive(Debug, Default)]
struct MoverRows {
    /// The movers' rows (all j > the mover): `nbr[row[k]..row[k + 1]]` for the range's k-th
    /// mover.
    row: Vec<u32>,
    nbr: Vec<u32>,
    /// Pairs (i, m) of a non-mover i < mover m, found from the mover, in increasing m.
    found: Vec<(u32, u32)>,
    /// The vector distance test's hits for one mover (positions in the cell order).
    hits: Vec<u32>,
}

impl<H: Copy + Default + Send + Sync> NeighbourList<H> {
    /// Rebuilds the list in part if that is allowed and worth it (see the module docs); false
    /// (nothing changed) when a full rebuild is needed instead.
    pub(super) fn try_partial_rebuild(
        &mut self,
        p: &mut Particles,
        keep: &[bool],
        team: Option<(&Team, usize)>,
    ) -> bool {
        let n_old = p.len();
        let s = &mut self.partial;
        if !self.partial_rebuilds
            || self.pos_at_build.len() != n_old
            || s.since_full >= MAX_PARTIALS
        {
            return false;
        }
        // a mover is farther from its reference than MOVER_DISTANCE of twice its allowance
        // (a quarter skin for an allowance of skin/2)
        s.moved.clear();
        let (mut kept, mut movers) = (0usize, 0usize);
        let refs = self.pos_at_build.iter().zip(&self.allow);
        for ((x, (r, a)), &k) in p.pos.iter().zip(refs).zip(keep) {
            let lim = MOVER_DISTANCE * (2.0 * a);
            let m = (*x - *r).length_squared() > lim * lim;
            s.moved.push(m);
            kept += k as usize;
            movers += (m && k) as usize;
        }
        if 4 * movers > kept {
            return false;
        }
        s.since_full += 1;
        s.count += 1;

        // drop the discharged particles, keeping the order (so rows stay sorted)
        self.order.clear();
        s.new_of_old.clear();
        s.new_of_old.resize(n_old, u32::MAX);
        for (i, &k) in keep.iter().enumerate() {
            if k {
                s.new_of_old[i] = self.order.len() as u32;
                self.order.push(i as u32);
            }
        }
        let n = self.order.len();
        if n < n_old {
            p.reorder(&self.order, &mut self.reorder, team);
        }
        // the movers' references are where they are now and their allowances from their
        // speeds now, the others' stay; in place, as order[k] >= k increases with k, so no
        // reference is read after it was overwritten
        let (half, t_a) = (0.5 * self.skin, self.allowance_time);
        for (k, ((x, v), &o)) in p.pos.iter().zip(&p.vel).zip(&self.order).enumerate() {
            let o = o as usize;
            if s.moved[o] {
                self.pos_at_build[k] = *x;
                self.allow[k] = allowance(v.length(), t_a, half);
            } else {
                self.pos_at_build[k] = self.pos_at_build[o];
                self.allow[k] = self.allow[o];
            }
        }
        self.pos_at_build.truncate(n);
        self.allow.truncate(n);
        self.wide = scan_radii(&self.allow, &p.radius, half, &mut self.scan_radius);
        s.moved_new.clear();
        s.moved_new
            .extend(self.order.iter().map(|&o| s.moved[o as usize]));

        // the movers' pairs, from a grid of the references
        s.all_kept.clear();
        s.all_kept.resize(n, true);
        let rmax = self.scan_radius.iter().copied().fold(0.0, f64::max);
        let min_cell = 2.0 * rmax + self.skin;
        self.grid.bin(
            &self.pos_at_build,
            &s.all_kept,
            min_cell,
            &mut s.by_cell,
            team,
        );
        let vector = self.vector_scan;
        let refs = &self.pos_at_build;
        for v in self.soa.iter_mut().chain([&mut s.sorted_radius]) {
            v.clear();
        }
        if vector != PairKernel::Scalar {
            for (a, v) in self.soa.iter_mut().enumerate() {
                v.extend(s.by_cell.iter().map(|&j| refs[j as usize][a]));
            }
            let r = s.by_cell.iter().map(|&j| self.scan_radius[j as usize]);
            s.sorted_radius.extend(r);
        }
        std::mem::swap(&mut self.row, &mut self.old_row);
        std::mem::swap(&mut self.nbr, &mut self.old_nbr);
        std::mem::swap(&mut self.hist, &mut self.old_hist);
        let [sx, sy, sz] = &self.soa;
        let scan = PartialScan {
            sorted: (vector != PairKernel::Scalar)
                .then_some(([&sx[..], sy, sz], &s.sorted_radius[..])),
            vector,
            refs: &self.pos_at_build,
            radius: &self.scan_radius,
            skin: self.skin,
            grid: &self.grid,
            by_cell: &s.by_cell,
            moved_old: &s.moved,
            moved: &s.moved_new,
            order: &self.order,
            new_of_old: (n < n_old).then_some(&s.new_of_old[..]),
            old_row: &self.old_row,
            old_nbr: &self.old_nbr,
            old_hist: &self.old_hist,
        };
        let split = team.map_or(n, |(_, m)| m.min(n));
        // the movers gather where the funnel flows, often on one side of the force pass's
        // split: their scan is split at the median mover instead (the rows below are not)
        let movers_split = team.map_or(n, |_| median_mover(&s.moved_new));
        let [scan_a, scan_b] = &mut s.scans;
        match team {
            None => scan.movers(0..n, scan_a),
            Some((team, _)) => team.join(
                || scan.movers(0..movers_split, scan_a),
                || scan.movers(movers_split..n, scan_b),
            ),
        }
        let second: &[(u32, u32)] = if team.is_some() { &scan_b.found } else { &[] };
        // the non-movers' new pairs by row: the movers came in increasing order, and the
        // counting sort is stable, so each row's are sorted
        s.extra_start.clear();
        s.extra_start.resize(n + 2, 0);
        for &(i, _) in scan_a.found.iter().chain(second) {
            s.extra_start[i as usize + 2] += 1;
        }
        for i in 1..=n {
            s.extra_start[i + 1] += s.extra_start[i];
        }
        s.extra.clear();
        s.extra.resize(s.extra_start[n + 1] as usize, 0);
        for &(i, m) in scan_a.found.iter().chain(second) {
            let slot = &mut s.extra_start[i as usize + 1];
            s.extra[*slot as usize] = m;
            *slot += 1;
        }
        let extra = Extra {
            start: &s.extra_start,
            pairs: &s.extra,
        };

        self.row.clear();
        self.nbr.clear();
        self.hist.clear();
        self.row.push(0);
        let (row, nbr, hist) = (&mut self.row, &mut self.nbr, &mut self.hist);
        let scanned = MoverScans {
            first: scan_a,
            second: scan_b,
            in_first: scan_a.row.len() - 1,
        };
        match team {
            None => scan.rows(0..n, 0, &scanned, &extra, (row, nbr, hist)),
            Some((team, _)) => {
                let out_b = empty_rows(&mut self.scratch_b);
                let movers_before = s.moved_new[..split].iter().filter(|&&m| m).count();
                let (scan, extra, scanned) = (&scan, &extra, &scanned);
                team.join(
                    || scan.rows(0..split, 0, scanned, extra, (row, nbr, hist)),
                    || scan.rows(split..n, movers_before, scanned, extra, out_b),
                );
            }
        }
        self.finish_rows(team.map(|(t, _)| t), split);
        true
    }
}

/// The index up to which half of the movers (`moved`, true for a mover) lie, rounded up.
fn median_mover(moved: &[bool]) -> usize {
    let half = moved.iter().filter(|&&m| m).count().div_ceil(2);
    let mut seen = 0;
    for (i, &m) in moved.iter().enumerate() {
        if seen == half {
            return i;
        }
        seen += m as usize;
    }
    moved.len()
}

/// The movers' rows as the two parts of their scan found them: the first `in_first` movers'
/// in `first`, the others' in `second`.
struct MoverScans<'a> {
    first: &'a MoverRows,
    second: &'a MoverRows,
    in_first: usize,
}

impl MoverScans<'_> {
    /// The row of the `k`-th mover (in particle order).
    fn row(&self, k: usize) -> &[u32] {
        let (rows, k) = if k < self.in_first {
            (self.first, k)
        } else {
            (self.second, k - self.in_first)
        };
        &rows.nbr[rows.row[k] as usize..rows.row[k + 1] as usize]
    }
}

/// The non-movers' new pairs with movers, by row: those of row i are
/// `pairs[start[i]..start[i + 1]]`, sorted.
struct Extra<'a> {
    start: &'a [u32],
    pairs: &'a [u32],
}

/// What the two parts of a partial rebuild read.
struct PartialScan<'a, H> {
    /// The references and the scan radii after the rebuild.
    refs: &'a [DVec3],
    radius: &'a [f64],
    skin: f64,
    /// The grid of `refs`, and the particles sorted by its cells.
    grid: &'a CellGrid,
    by_cell: &'a [u32],
    /// The references' x, y, z and the radii in the order of `by_cell`, for the distance test
    /// of `vector` (the caller checked the CPU); `None`: the scalar loop.
    sorted: Option<([&'a [f64]; 3], &'a [f64])>,
    vector: PairKernel,
    /// Mover flags indexed as before and as after the rebuild.
    moved_old: &'a [bool],
    moved: &'a [bool],
    order: &'a [u32],
    /// New index of each old one where particles were dropped (`u32::MAX`: dropped).
    new_of_old: Option<&'a [u32]>,
    old_row: &'a [u32],
    old_nbr: &'a [u32],
    old_hist: &'a [H],
}

impl<H: Copy + Default> PartialScan<'_, H> {
    /// The pairs of the movers in `range` with every sphere whose reference is within
    /// the two scan radii + skin of theirs (all 27 cells around: both halves of the list).
    fn movers(&self, range: std::ops::Range<usize>, out: &mut MoverRows) {
        let (g, refs) = (self.grid, self.refs);
        out.row.clear();
        out.row.push(0);
        out.nbr.clear();
        out.found.clear();
        for m in range {
            if !self.moved[m] {
                continue;
            }
            let (xm, rm) = (refs[m], self.radius[m] + self.skin);
            let c = g.cell_coords(m);
            let row_start = out.nbr.len();
            let mut strips = [(0usize, 0usize); 9];
            let mut n_strips = 0;
            for z in c[2].saturating_sub(1)..(c[2] + 2).min(g.dims[2]) {
                for y in c[1].saturating_sub(1)..(c[1] + 2).min(g.dims[1]) {
                    let a = g.index([c[0].saturating_sub(1), y, z]);
                    let b = g.index([(c[0] + 1).min(g.dims[0] - 1), y, z]);
                    strips[n_strips] = (g.start[a] as usize, g.start[b + 1] as usize);
                    n_strips += 1;
                }
            }
            let strips = &strips[..n_strips];
            let mut keep = |j: u32| {
                let ju = j as usize;
                if ju > m {
                    out.nbr.push(j);
                } else if ju < m && !self.moved[ju] {
                    out.found.push((j, m as u32));
                }
            };
            // the vector test computes the scalar one's quantities with the same operations
            // (`avx2_scan`), so the hits are the same
            out.hits.clear();
            match self.sorted {
                Some((pos, radius))
                    if push_row_vector(self.vector, xm, rm, strips, pos, radius, &mut out.hits) =>
                {
                    for &k in &out.hits {
                        keep(self.by_cell[k as usize]);
                    }
                }
                _ => {
                    for &(a, b) in strips {
                        for &j in &self.by_cell[a..b] {
                            let cut = rm + self.radius[j as usize];
                            if (xm - refs[j as usize]).length_squared() < cut * cut {
                                keep(j);
                            }
                        }
                    }
                }
            }
            out.nbr[row_start..].sort_unstable();
            out.row.push(out.nbr.len() as u32);
        }
    }

    /// Appends the rows of `range` (whose movers' scan is `movers`) to `out` (row ends, entries,
    /// histories). A row is the sorted merge of its fresh pairs (a mover's scan, or a
    /// non-mover's new pairs with movers) and, for a non-mover, its old entries with
    /// non-movers; an old entry's history goes to the new entry of the same pair.
    fn rows(
        &self,
        range: std::ops::Range<usize>,
        first_mover: usize,
        movers: &MoverScans<'_>,
        extra: &Extra<'_>,
        out: (&mut Vec<u32>, &mut Vec<u32>, &mut Vec<H>),
    ) {
        let (row, nbr, hist) = out;
        let mut k_mover = first_mover;
        for i in range {
            let o = self.order[i] as usize;
            let old = self.old_row[o] as usize..self.old_row[o + 1] as usize;
            let fresh = if self.moved[i] {
                k_mover += 1;
                movers.row(k_mover - 1)
            } else {
                &extra.pairs[extra.start[i] as usize..extra.start[i + 1] as usize]
            };
            let keep_old = !self.moved[i];
            if keep_old && fresh.is_empty() {
                // most rows: a non-mover without new pairs keeps its old entries with
                // non-movers, in their order (no merge)
                for k in old {
                    let oj = self.old_nbr[k] as usize;
                    let j = self.new_of_old.map_or(oj as u32, |m| m[oj]);
                    if j != u32::MAX && !self.moved_old[oj] {
                        nbr.push(j);
                        hist.push(self.old_hist[k]);
                    }
                }
                row.push(nbr.len() as u32);
                continue;
            }
            let mut f = 0;
            for k in old {
                let oj = self.old_nbr[k] as usize;
                let j = self.new_of_old.map_or(oj as u32, |m| m[oj]);
                if j == u32::MAX {
                    continue;
                }
                while f < fresh.len() && fresh[f] < j {
                    nbr.push(fresh[f]);
                    hist.push(H::default());
                    f += 1;
                }
                if f < fresh.len() && fresh[f] == j {
                    // a pair scanned again that was listed before
                    nbr.push(j);
                    hist.push(self.old_hist[k]);
                    f += 1;
                } else if keep_old && !self.moved_old[oj] {
                    nbr.push(j);
                    hist.push(self.old_hist[k]);
                }
            }
            for &j in &fresh[f..] {
                nbr.push(j);
                hist.push(H::default());
            }
            row.push(nbr.len() as u32);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::median_mover;

    #[test]
    fn the_median_mover_halves_the_movers() {
        let (t, f) = (true, false);
        // four movers: two before index 3
        assert_eq!(median_mover(&[f, t, t, f, t, t]), 3);
        // three movers: two (rounded up) before the split
        assert_eq!(median_mover(&[t, f, t, f, t]), 3);
        assert_eq!(median_mover(&[f, f, f]), 0);
        assert_eq!(median_mover(&[]), 0);
        assert_eq!(median_mover(&[t]), 1);
    }
}
