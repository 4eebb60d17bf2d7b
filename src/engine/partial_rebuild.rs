//! Partial rebuild of the Verlet list: only the pairs of the spheres that moved are scanned
//! again (performance issue: the discharge rebuilds every 11 steps, and at each of those
//! rebuilds 5–8% of the spheres had moved more than a quarter skin).
//!
//! The invariant, with s the skin and x_ref,i the *reference position* of sphere i (where it
//! was when its pairs were last scanned; `pos_at_build`): the list holds every pair with
//!
//!   |x_ref,i − x_ref,j| < r_i + r_j + s,
//!
//! and a rebuild is due as soon as some sphere is s/2 or more from its own reference. Between
//! rebuilds every pair that touches is therefore listed:
//! |x_i − x_j| ≥ |x_ref,i − x_ref,j| − |x_i − x_ref,i| − |x_j − x_ref,j| > r_i + r_j.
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

use super::neighbour::NeighbourList;
use super::particles::Particles;
use super::team::Team;
use glam::DVec3;

/// A sphere more than this many skins from its reference is a mover (its pairs are scanned
/// again). Between s/4 and s/2 a non-mover can still go on until it reaches s/2.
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
    all_kept: Vec<bool>,
    refs: Vec<DVec3>,
    /// The movers' rows (all j > the mover): `mover_nbr[mover_row[k]..mover_row[k + 1]]` for
    /// the k-th mover.
    mover_row: Vec<u32>,
    mover_nbr: Vec<u32>,
    /// Pairs (i, m) with a non-mover i < mover m, found from the mover, then sorted by i.
    found: Vec<(u32, u32)>,
    extra_start: Vec<u32>,
    extra: Vec<u32>,
    /// Partial rebuilds since the last full one.
    pub since_full: u32,
    /// Partial rebuilds in all.
    pub count: u64,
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
        let lim = MOVER_DISTANCE * self.skin;
        let lim2 = lim * lim;
        s.moved.clear();
        let (mut kept, mut movers) = (0usize, 0usize);
        for ((x, r), &k) in p.pos.iter().zip(&self.pos_at_build).zip(keep) {
            let m = (*x - *r).length_squared() > lim2;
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
        // the movers' references are where they are now, the others' stay
        s.refs.clear();
        for (x, &o) in p.pos.iter().zip(&self.order) {
            let o = o as usize;
            s.refs
                .push(if s.moved[o] { *x } else { self.pos_at_build[o] });
        }
        std::mem::swap(&mut self.pos_at_build, &mut s.refs);
        let refs = &self.pos_at_build;
        let moved = |i: usize| s.moved[self.order[i] as usize];

        // the movers' pairs, from a grid of the references
        s.all_kept.clear();
        s.all_kept.resize(n, true);
        let min_cell = 2.0 * p.max_radius() + self.skin;
        self.grid.bin(refs, &s.all_kept, min_cell, &mut s.by_cell);
        let g = &self.grid;
        s.mover_row.clear();
        s.mover_row.push(0);
        s.mover_nbr.clear();
        s.found.clear();
        for m in 0..n {
            if !moved(m) {
                continue;
            }
            let (xm, rm) = (refs[m], p.radius[m] + self.skin);
            let c = g.cell_coords(m);
            let row_start = s.mover_nbr.len();
            for z in c[2].saturating_sub(1)..(c[2] + 2).min(g.dims[2]) {
                for y in c[1].saturating_sub(1)..(c[1] + 2).min(g.dims[1]) {
                    let a = g.index([c[0].saturating_sub(1), y, z]);
                    let b = g.index([(c[0] + 1).min(g.dims[0] - 1), y, z]);
                    let cells = &s.by_cell[g.start[a] as usize..g.start[b + 1] as usize];
                    for &j in cells {
                        let ju = j as usize;
                        let cut = rm + p.radius[ju];
                        if ju == m || (xm - refs[ju]).length_squared() >= cut * cut {
                            continue;
                        }
                        if ju > m {
                            s.mover_nbr.push(j);
                        } else if !moved(ju) {
                            s.found.push((j, m as u32));
                        }
                    }
                }
            }
            s.mover_nbr[row_start..].sort_unstable();
            s.mover_row.push(s.mover_nbr.len() as u32);
        }
        // the non-movers' new pairs by row; the movers came in increasing order, and the
        // counting sort is stable, so each row's are sorted
        s.extra_start.clear();
        s.extra_start.resize(n + 2, 0);
        for &(i, _) in &s.found {
            s.extra_start[i as usize + 2] += 1;
        }
        for i in 1..=n {
            s.extra_start[i + 1] += s.extra_start[i];
        }
        s.extra.clear();
        s.extra.resize(s.found.len(), 0);
        for &(i, m) in &s.found {
            let slot = &mut s.extra_start[i as usize + 1];
            s.extra[*slot as usize] = m;
            *slot += 1;
        }

        // the new rows: a mover's from its scan, a non-mover's the old row without the movers
        // merged with its new pairs; histories carried over by walking the old row alongside
        std::mem::swap(&mut self.row, &mut self.old_row);
        std::mem::swap(&mut self.nbr, &mut self.old_nbr);
        std::mem::swap(&mut self.hist, &mut self.old_hist);
        self.row.clear();
        self.nbr.clear();
        self.hist.clear();
        self.row.push(0);
        self.owner.clear();
        let mut k_mover = 0;
        let (old_nbr, old_hist) = (&self.old_nbr, &self.old_hist);
        let dropped = n < n_old;
        for i in 0..n {
            let o = self.order[i] as usize;
            let old = self.old_row[o] as usize..self.old_row[o + 1] as usize;
            // the new row is a sorted merge of `fresh` (a mover's scan, or a non-mover's new
            // pairs with movers) and, for a non-mover, its old entries with non-movers; an old
            // entry's history goes to the new entry of the same pair
            let fresh = if moved(i) {
                let (a, b) = (s.mover_row[k_mover], s.mover_row[k_mover + 1]);
                k_mover += 1;
                &s.mover_nbr[a as usize..b as usize]
            } else {
                &s.extra[s.extra_start[i] as usize..s.extra_start[i + 1] as usize]
            };
            let keep_old = !moved(i);
            let mut f = 0;
            for k in old {
                let oj = old_nbr[k] as usize;
                let j = if dropped { s.new_of_old[oj] } else { oj as u32 };
                if j == u32::MAX {
                    continue;
                }
                while f < fresh.len() && fresh[f] < j {
                    self.nbr.push(fresh[f]);
                    self.hist.push(H::default());
                    f += 1;
                }
                if f < fresh.len() && fresh[f] == j {
                    // a pair scanned again that was listed before
                    self.nbr.push(j);
                    self.hist.push(old_hist[k]);
                    f += 1;
                } else if keep_old && !s.moved[oj] {
                    self.nbr.push(j);
                    self.hist.push(old_hist[k]);
                }
            }
            for &j in &fresh[f..] {
                self.nbr.push(j);
                self.hist.push(H::default());
            }
            let row_len = self.nbr.len() - self.owner.len();
            self.owner.extend(std::iter::repeat_n(i as u32, row_len));
            self.row.push(self.nbr.len() as u32);
        }
        true
    }
}
