//! Linked-cell grid and Verlet half list with a skin, with per-pair contact history that
//! survives rebuilds and re-ordering.
//!
//! The list holds every pair (i < j) closer than r_i + r_j + skin when it was built. It stays
//! valid while no particle has moved more than skin/2 since (two particles approach by at most
//! skin), so it is rebuilt only then (LIGGGHTS `neighbor ... bin` with `neigh_modify delay 0`).
//! At a rebuild the particles are first sorted by cell, which keeps neighbours close in memory.
//! Most rebuilds of a discharge scan again only the pairs of the spheres that moved
//! (`engine::partial_rebuild`): "when it was built" is then per sphere, each sphere's
//! reference position, and a rebuild is due when one sphere moved skin/2 from its own.
//!
//! Per-sphere allowances (performance issue: in a discharge most rebuilds were set off by the
//! spheres in free fall below the outlet). Sphere i may move a_i from its reference before a
//! rebuild is due, a_i = |v_i| t_a set from its speed when its pairs are scanned, at least
//! skin/2 and at most [`MAX_ALLOWANCE`] skin/2 (t_a = [`ALLOWANCE_STEPS`] time steps: a sphere
//! that keeps its speed uses its allowance up in about that many steps). The list holds every
//! pair with |x_ref,i − x_ref,j| < r_i + r_j + a_i + a_j, so a pair not listed is apart while
//! both are within their allowances: |x_i − x_j| ≥ |x_ref,i − x_ref,j| − a_i − a_j ≥ r_i + r_j.
//! The scans test it as (r_i + a_i − skin/2) + (r_j + a_j − skin/2) + skin, the spheres'
//! *scan radii* in place of their radii; with every a_i = skin/2 that is the test above, bit
//! for bit. Filtered lists (clumps, pair-excluding bonds) keep every a_i = skin/2.

use super::kernel::PairKernel;
use super::partial_rebuild::PartialScratch;
use super::particles::{Particles, ReorderScratch};
use super::split_fill;
use super::team::Team;
use glam::DVec3;
use std::mem::MaybeUninit;

/// The index of the cell at coordinates `c` in a grid of `dims` cells (x fastest).
fn cell_index(dims: [usize; 3], c: [usize; 3]) -> usize {
    (c[2] * dims[1] + c[1]) * dims[0] + c[0]
}

/// Cell grid over the particles' bounding box; cells hold contiguous index ranges once the
/// particles are sorted by cell.
#[derive(Debug, Default)]
pub struct CellGrid {
    pub origin: DVec3,
    pub cell: f64,
    pub dims: [usize; 3],
    /// `start[c]..start[c+1]` are the (sorted) particles of cell c.
    pub start: Vec<u32>,
    cell_of: Vec<u32>,
    /// The cell coordinates of each particle (indexed as `pos` was at the binning), for the
    /// pair scan: computed once per rebuild, not again per row (three divisions).
    coords_of: Vec<[u32; 3]>,
}

impl CellGrid {
    /// The cell coordinates of particle `i` (indexed as at the last binning).
    pub(super) fn cell_coords(&self, i: usize) -> [usize; 3] {
        self.coords_of[i].map(|x| x as usize)
    }

    pub(super) fn index(&self, c: [usize; 3]) -> usize {
        cell_index(self.dims, c)
    }

    /// Bins `pos` into cells of at least `min_cell` and returns in `order` the particles with
    /// `keep[i]` sorted by cell (counting sort: stable, so deterministic). The grid spans the
    /// bounding box of all of `pos`, dropped particles included, and `start` counts only the
    /// kept ones: the grid and the order of sorting all and dropping afterwards, in one pass
    /// fewer over the cells and the particles.
    ///
    /// With a `team` and a split point (the force pass's, so that each thread reads the
    /// positions it wrote in the step), each thread finds the bounds and the cells of its own
    /// part of the particles; the order is the same.
    pub(super) fn bin(
        &mut self,
        pos: &[DVec3],
        keep: &[bool],
        min_cell: f64,
        order: &mut Vec<u32>,
        team: Option<(&Team, usize)>,
    ) {
        let n = pos.len();
        debug_assert_eq!(keep.len(), n);
        let bounds = |pos: &[DVec3]| {
            let far = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
            pos.iter().fold(far, |(lo, hi), p| (lo.min(*p), hi.max(*p)))
        };
        let m = team.map_or(n, |(_, m)| m.min(n));
        let (mut lo, mut hi) = match team {
            None => bounds(pos),
            Some((team, _)) => {
                let (mut a, mut b) = (bounds(&[]), bounds(&[]));
                team.join(|| a = bounds(&pos[..m]), || b = bounds(&pos[m..]));
                // min and max select: the bounds do not depend on where the parts meet
                (a.0.min(b.0), a.1.max(b.1))
            }
        };
        if n == 0 {
            lo = DVec3::ZERO;
            hi = DVec3::ZERO;
        }
        // keep the number of cells bounded (particles flying far apart must not blow memory up)
        let ext = (hi - lo).max(DVec3::splat(min_cell));
        let mut cell = min_cell;
        let max_cells = (8 * n).max(64) as f64;
        while (ext.x / cell + 1.0) * (ext.y / cell + 1.0) * (ext.z / cell + 1.0) > max_cells {
            cell *= 1.5;
        }
        self.origin = lo;
        self.cell = cell;
        self.dims = [
            (ext.x / cell) as usize + 1,
            (ext.y / cell) as usize + 1,
            (ext.z / cell) as usize + 1,
        ];
        let ncell = self.dims[0] * self.dims[1] * self.dims[2];
        // every slot is written below
        self.cell_of.resize(n, 0);
        self.coords_of.resize(n, [0; 3]);
        let (origin, dims) = (self.origin, self.dims);
        let cells = |pos: &[DVec3], cell_of: &mut [u32], coords_of: &mut [[u32; 3]]| {
            for ((p, c), xyz) in pos.iter().zip(cell_of).zip(coords_of) {
                let q = (*p - origin) / cell;
                let f = |x: f64, d: usize| (x.max(0.0) as usize).min(d - 1);
                let [x, y, z] = [f(q.x, dims[0]), f(q.y, dims[1]), f(q.z, dims[2])];
                *c = cell_index(dims, [x, y, z]) as u32;
                *xyz = [x as u32, y as u32, z as u32];
            }
        };
        match team {
            None => cells(pos, &mut self.cell_of, &mut self.coords_of),
            Some((team, _)) => {
                let (ca, cb) = self.cell_of.split_at_mut(m);
                let (xa, xb) = self.coords_of.split_at_mut(m);
                team.join(|| cells(&pos[..m], ca, xa), || cells(&pos[m..], cb, xb));
            }
        }
        // the count of cell c goes to start[c + 2]: after the prefix sum start[c + 1] is where
        // cell c begins, the fill pointer that ends where cell c + 1 begins
        self.start.clear();
        self.start.resize(ncell + 2, 0);
        for (&c, &k) in self.cell_of.iter().zip(keep) {
            self.start[c as usize + 2] += k as u32;
        }
        for c in 1..=ncell {
            self.start[c + 1] += self.start[c];
        }
        let kept = self.start[ncell + 1] as usize;
        order.clear();
        order.resize(kept, 0);
        for (i, (&c, &k)) in self.cell_of.iter().zip(keep).enumerate() {
            if k {
                let slot = &mut self.start[c as usize + 1];
                order[*slot as usize] = i as u32;
                *slot += 1;
            }
        }
        self.start.truncate(ncell + 1);
    }
}

// bonds issue: pairs excluded from the list (members of one clump; bonded pairs in the
// YADE-compatible bond mode). The filter is a type parameter, so the unfiltered rebuild has no
// check at all, and the filtered one checks only pairs within the cut-off.
/// Pairs that must not be in the neighbour list. Indices are those *before* the rebuild's
/// re-ordering (the callers' own per-particle data is indexed that way until it is remapped).
pub trait PairFilter {
    /// True for a filter that never excludes (the vector scan can then skip the check).
    const NONE: bool = false;
    fn excluded(&self, old_i: u32, old_j: u32) -> bool;
}

/// No pair is excluded.
pub struct NoFilter;

impl PairFilter for NoFilter {
    const NONE: bool = true;
    #[inline(always)]
    fn excluded(&self, _: u32, _: u32) -> bool {
        false
    }
}

/// Excluded when either filter excludes.
pub struct BothFilters<'a, A: PairFilter, B: PairFilter>(pub &'a A, pub &'a B);

impl<A: PairFilter, B: PairFilter> PairFilter for BothFilters<'_, A, B> {
    #[inline(always)]
    fn excluded(&self, i: u32, j: u32) -> bool {
        self.0.excluded(i, j) || self.1.excluded(i, j)
    }
}

/// The largest per-sphere allowance, in units of skin/2 (see the module's doc).
pub const MAX_ALLOWANCE: f64 = 2.0;

/// The allowance time t_a in time steps: a_i = |v_i| t_a within [skin/2, MAX_ALLOWANCE
/// skin/2]. Replayed on a discharge of the default funnel, 25 steps with a cap of 2 cut its
/// rebuilds from 990 to 515 in 8,000 steps for 2% more list entries ("2026-12-25 (second
/// session)" in `reports/performance.md`).
pub const ALLOWANCE_STEPS: f64 = 25.0;

/// How far a sphere moving at `speed` (m/s) may go from its reference before a rebuild (m):
/// `speed t_a` within [`half_skin`, `MAX_ALLOWANCE half_skin`] (`half_skin` for a NaN speed,
/// and wherever `t_a` <= 0: the plain Verlet list).
#[inline]
pub fn allowance(speed: f64, t_a: f64, half_skin: f64) -> f64 {
    let a = speed * t_a;
    if a > half_skin {
        a.min(MAX_ALLOWANCE * half_skin)
    } else {
        half_skin
    }
}

/// Fills `out` with the scan radii r_i + (a_i − skin/2) of `radius` and the allowances
/// `allow`; true when some allowance exceeds `half_skin`.
pub(super) fn scan_radii(
    allow: &[f64],
    radius: &[f64],
    half_skin: f64,
    out: &mut Vec<f64>,
) -> bool {
    out.clear();
    out.extend(radius.iter().zip(allow).map(|(r, a)| r + (a - half_skin)));
    allow.iter().any(|a| *a > half_skin)
}

/// Verlet half list in compressed rows: the neighbours of i are `nbr[row[i]..row[i+1]]`, all
/// with index > i, and `hist[k]` is the contact history of pair k.
#[derive(Debug)]
pub struct NeighbourList<H: Copy + Default + Send + Sync> {
    /// Skin distance (m).
    pub skin: f64,
    pub row: Vec<u32>,
    pub nbr: Vec<u32>,
    /// The row (particle i) of each entry, for scans that run across row ends.
    pub owner: Vec<u32>,
    pub hist: Vec<H>,
    pub grid: CellGrid,
    pub(super) old_row: Vec<u32>,
    pub(super) old_nbr: Vec<u32>,
    pub(super) old_hist: Vec<H>,
    pub(super) pos_at_build: Vec<DVec3>,
    /// Per sphere: its allowance a_i (m), how far it may move from its reference (the module's
    /// doc), and its scan radius r_i + a_i − skin/2 (m).
    pub(super) allow: Vec<f64>,
    pub(super) scan_radius: Vec<f64>,
    allow_spare: Vec<f64>,
    /// Some allowance exceeds skin/2 (else the uniform test of the kick is the exact one).
    pub(super) wide: bool,
    /// The allowance time t_a in time steps ([`ALLOWANCE_STEPS`] unless changed; 0 keeps every
    /// allowance at skin/2, the plain Verlet list), and in seconds (the world sets it from its
    /// time step before each rebuild).
    pub allowance_steps: f64,
    pub allowance_time: f64,
    /// new index -> index before the last rebuild
    pub order: Vec<u32>,
    pub(super) reorder: ReorderScratch,
    pub rebuilds: u64,
    /// Rows, neighbours and history of the second thread's half in a two-thread rebuild.
    pub(super) scratch_b: (Vec<u32>, Vec<u32>, Vec<H>),
    /// Run the distance test with this kernel's instructions ([`super::avx512_scan`],
    /// [`super::avx2_scan`]; `Scalar`: the scalar loop) where no pair is filtered out; the
    /// caller checked that the CPU has them. The list is the same either way.
    pub vector_scan: PairKernel,
    /// x, y, z of the re-ordered particles in separate arrays for the vector distance test
    /// (contiguous loads instead of strided gathers); at a partial rebuild the references' in
    /// the order of its grid. Read only during a rebuild.
    pub(super) soa: [Vec<f64>; 3],
    /// Rebuild in part where allowed (`engine::partial_rebuild`); false: every rebuild full.
    pub partial_rebuilds: bool,
    pub(super) partial: PartialScratch,
}

impl<H: Copy + Default + Send + Sync> NeighbourList<H> {
    pub fn new(skin: f64) -> Self {
        NeighbourList {
            skin,
            row: vec![0],
            nbr: Vec::new(),
            owner: Vec::new(),
            hist: Vec::new(),
            grid: CellGrid::default(),
            old_row: Vec::new(),
            old_nbr: Vec::new(),
            old_hist: Vec::new(),
            pos_at_build: Vec::new(),
            allow: Vec::new(),
            scan_radius: Vec::new(),
            allow_spare: Vec::new(),
            wide: false,
            allowance_steps: ALLOWANCE_STEPS,
            allowance_time: 0.0,
            order: Vec::new(),
            reorder: ReorderScratch::default(),
            rebuilds: 0,
            scratch_b: (Vec::new(), Vec::new(), Vec::new()),
            vector_scan: PairKernel::Scalar,
            soa: [Vec::new(), Vec::new(), Vec::new()],
            partial_rebuilds: true,
            partial: PartialScratch::default(),
        }
    }

    /// Each sphere's reference position (where its pairs were last scanned; all the same
    /// build's after a full rebuild) and the squared smallest allowance (skin/2)^2: a rebuild
    /// may be due only once a sphere is farther than that from its reference
    /// ([`Self::needs_rebuild`] tells).
    pub fn build_positions(&self) -> (&[DVec3], f64) {
        (&self.pos_at_build, 0.25 * self.skin * self.skin)
    }

    /// Each sphere's allowance (m; see the module's doc), in the particles' order.
    pub fn allowances(&self) -> &[f64] {
        &self.allow
    }

    /// True when some allowance exceeds skin/2, so that a sphere farther than skin/2 from its
    /// reference does not by itself make a rebuild due.
    pub fn wide_allowances(&self) -> bool {
        self.wide
    }

    /// Partial rebuilds so far (`engine::partial_rebuild`).
    pub fn partial_rebuild_count(&self) -> u64 {
        self.partial.count
    }

    /// True when some sphere is farther from its reference than its allowance (skin/2 unless
    /// [`Self::wide_allowances`]).
    pub fn needs_rebuild(&self, pos: &[DVec3]) -> bool {
        if pos.len() != self.pos_at_build.len() {
            return true;
        }
        if !self.wide {
            let lim2 = 0.25 * self.skin * self.skin;
            return pos
                .iter()
                .zip(&self.pos_at_build)
                .any(|(p, q)| (*p - *q).length_squared() > lim2);
        }
        pos.iter()
            .zip(&self.pos_at_build)
            .zip(&self.allow)
            .any(|((p, q), a)| (*p - *q).length_squared() > a * a)
    }

    /// Sets the allowances of the spheres `vel` (all at skin/2 for `uniform`); the scan radii
    /// and `wide` are left to [`Self::refresh_scan_radii`].
    fn set_allowances(&mut self, vel: &[DVec3], uniform: bool) {
        let (half, t_a) = (0.5 * self.skin, self.allowance_time);
        self.allow.clear();
        if uniform {
            self.allow.resize(vel.len(), half);
        } else {
            self.allow
                .extend(vel.iter().map(|v| allowance(v.length(), t_a, half)));
        }
    }

    /// The scan radii and `wide` from the allowances.
    pub(super) fn refresh_scan_radii(&mut self, radius: &[f64]) {
        self.wide = scan_radii(&self.allow, radius, 0.5 * self.skin, &mut self.scan_radius);
    }

    /// Rebuilds the list. Particles with `keep[i] == false` are dropped; the rest are sorted by
    /// cell. Returns the map new index -> old index (`self.order`), which callers use to carry
    /// their own per-particle data along.
    pub fn rebuild(
        &mut self,
        p: &mut Particles,
        keep: &[bool],
        team: Option<(&Team, usize)>,
    ) -> &[u32] {
        self.rebuild_filtered(p, keep, &NoFilter, team)
    }

    /// [`Self::rebuild`] without the pairs `filter` excludes (bonds issue).
    /// With a `team` and a split point (the particle index where the second thread's rows
    /// start, a hint for load balance), the pair scan runs on both threads; the list is the
    /// same either way.
    pub fn rebuild_filtered<F: PairFilter + Sync>(
        &mut self,
        p: &mut Particles,
        keep: &[bool],
        filter: &F,
        team: Option<(&Team, usize)>,
    ) -> &[u32] {
        self.rebuilds += 1;
        if F::NONE && self.try_partial_rebuild(p, keep, team) {
            return &self.order;
        }
        self.partial.since_full = 0;
        // the allowances from the speeds now, by the indices before the re-ordering, for the
        // cell size; then re-ordered with the particles
        self.set_allowances(&p.vel, !F::NONE);
        let half = 0.5 * self.skin;
        let scan_r = p
            .radius
            .iter()
            .zip(&self.allow)
            .map(|(r, a)| r + (a - half));
        let rmax = scan_r.fold(0.0, f64::max);
        let min_cell = 2.0 * rmax + self.skin;
        let mut order = std::mem::take(&mut self.order);
        self.grid.bin(&p.pos, keep, min_cell, &mut order, team);
        p.reorder(&order, &mut self.reorder, team);
        self.order = order;
        let mut spare = std::mem::take(&mut self.allow_spare);
        spare.clear();
        spare.extend(self.order.iter().map(|&o| self.allow[o as usize]));
        self.allow_spare = std::mem::replace(&mut self.allow, spare);
        self.refresh_scan_radii(&p.radius);

        std::mem::swap(&mut self.row, &mut self.old_row);
        std::mem::swap(&mut self.nbr, &mut self.old_nbr);
        std::mem::swap(&mut self.hist, &mut self.old_hist);
        self.row.clear();
        self.nbr.clear();
        self.hist.clear();
        self.row.push(0);
        let n = p.len();
        let vector = if F::NONE {
            self.vector_scan
        } else {
            PairKernel::Scalar
        };
        for (a, v) in self.soa.iter_mut().enumerate() {
            let src = if vector != PairKernel::Scalar {
                &p.pos[..]
            } else {
                &[]
            };
            split_fill::map(v, src, team, |x| x[a]);
        }
        split_fill::map(&mut self.pos_at_build, &p.pos, team, |x| *x);
        let scan = RowScan {
            grid: &self.grid,
            pos: &p.pos,
            soa: [&self.soa[0], &self.soa[1], &self.soa[2]],
            radius: &self.scan_radius,
            order: &self.order,
            old_row: &self.old_row,
            old_nbr: &self.old_nbr,
            old_hist: &self.old_hist,
            skin: self.skin,
            filter,
            vector,
        };
        let m = team.map_or(n, |(_, split)| split.min(n));
        match team {
            None => scan.rows(0..n, &mut self.row, &mut self.nbr, &mut self.hist),
            Some((team, _)) => {
                // performance issue: the two ranges' rows are scanned at once, the second
                // into scratch rows that are appended (offsets shifted) afterwards
                let (rb, nb, hb) = empty_rows(&mut self.scratch_b);
                let (row, nbr, hist) = (&mut self.row, &mut self.nbr, &mut self.hist);
                let scan = &scan;
                team.join(
                    || scan.rows(0..m, row, nbr, hist),
                    || scan.rows(m..n, rb, nb, hb),
                );
            }
        }
        self.finish_rows(team.map(|(t, _)| t), m);
        &self.order
    }

    /// Completes a rebuild's rows: with a `team`, appends the second range's (the rows of
    /// particles `m..`, in `scratch_b`, offsets shifted), and lists the owner of every entry.
    pub(super) fn finish_rows(&mut self, team: Option<&Team>, m: usize) {
        let Some(team) = team else {
            self.owner.clear();
            for (i, w) in self.row.windows(2).enumerate() {
                self.owner
                    .extend(std::iter::repeat_n(i as u32, (w[1] - w[0]) as usize));
            }
            return;
        };
        let b = &self.scratch_b;
        // the second range's entries are copied into the list by the worker (see
        // split_fill) while this thread lists the first range's owners
        let (na, nb) = (self.nbr.len(), b.1.len());
        let shift = na as u32;
        self.row.extend(b.0[1..].iter().map(|r| r + shift));
        self.nbr.reserve(nb);
        self.hist.reserve(nb);
        self.owner.clear();
        self.owner.reserve(na + nb);
        let (own_a, own_b) = self.owner.spare_capacity_mut()[..na + nb].split_at_mut(na);
        let nbr_b = &mut self.nbr.spare_capacity_mut()[..nb];
        let hist_b = &mut self.hist.spare_capacity_mut()[..nb];
        let row = &self.row[..];
        team.join(
            || owners(own_a, &row[..=m], 0),
            || {
                owners(own_b, &row[m..], m);
                for (d, s) in nbr_b.iter_mut().zip(&b.1) {
                    d.write(*s);
                }
                for (d, s) in hist_b.iter_mut().zip(&b.2) {
                    d.write(*s);
                }
            },
        );
        // SAFETY: all na + nb owner slots (the two parts) and the nb appended entries of nbr
        // and hist were written just above
        unsafe {
            self.owner.set_len(na + nb);
            self.nbr.set_len(na + nb);
            self.hist.set_len(na + nb);
        }
    }

    pub fn pairs(&self) -> usize {
        self.nbr.len()
    }
}

/// The rows, entries and histories of `b` emptied (the rows' first offset 0), to be filled.
pub(super) fn empty_rows<H>(
    b: &mut (Vec<u32>, Vec<u32>, Vec<H>),
) -> (&mut Vec<u32>, &mut Vec<u32>, &mut Vec<H>) {
    b.0.clear();
    b.0.push(0);
    b.1.clear();
    b.2.clear();
    (&mut b.0, &mut b.1, &mut b.2)
}

/// The owner (row index) of each entry of `rows` (offsets into the whole list, the first
/// that of row `first`): `dst[k]` for entry `rows[0] + k`.
fn owners(dst: &mut [MaybeUninit<u32>], rows: &[u32], first: usize) {
    let base = rows[0] as usize;
    for (i, w) in rows.windows(2).enumerate() {
        for d in &mut dst[w[0] as usize - base..w[1] as usize - base] {
            d.write((first + i) as u32);
        }
    }
}

/// What the pair scan of a rebuild reads; [`RowScan::rows`] builds the rows of a range.
struct RowScan<'a, H, F> {
    grid: &'a CellGrid,
    pos: &'a [DVec3],
    /// The positions' components (filled only for the vector test).
    soa: [&'a [f64]; 3],
    /// The scan radii (the radii with every allowance at skin/2).
    radius: &'a [f64],
    order: &'a [u32],
    old_row: &'a [u32],
    old_nbr: &'a [u32],
    old_hist: &'a [H],
    skin: f64,
    filter: &'a F,
    /// The vector distance test of this kernel (no filter, CPU checked), or `Scalar`.
    vector: PairKernel,
}

impl<H: Copy + Default, F: PairFilter> RowScan<'_, H, F> {
    /// Appends the rows of particles `range`: their end offsets into `nbr` to `row`, their
    /// neighbours to `nbr`, and the history carried over to `hist`.
    fn rows(
        &self,
        range: std::ops::Range<usize>,
        row: &mut Vec<u32>,
        nbr: &mut Vec<u32>,
        hist: &mut Vec<H>,
    ) {
        let g = self.grid;
        for i in range {
            let pi = self.pos[i];
            let ri = self.radius[i];
            let oi = self.order[i];
            let c = g.coords_of[oi as usize].map(|x| x as usize);
            let row_start = nbr.len();
            // the rows of cells around i's cell that can hold a j > i: each row's three cells
            // are one contiguous run of the sorted particles, of which the part past i is
            // scanned. Cells are sorted by (z, y, x), so every cell of the rows below (z - 1)
            // and of the row before (y - 1, same z) comes before i's cell: those four of the
            // 3 x 3 rows hold only j < i and are left out
            let mut strips = [(0usize, 0usize); 5];
            let mut n_strips = 0;
            for dz in 0i64..=1 {
                let z = c[2] as i64 + dz;
                if z >= g.dims[2] as i64 {
                    continue;
                }
                for dy in -dz..=1 {
                    let y = c[1] as i64 + dy;
                    if y < 0 || y >= g.dims[1] as i64 {
                        continue;
                    }
                    let x0 = (c[0] as i64 - 1).max(0) as usize;
                    let x1 = (c[0] + 1).min(g.dims[0] - 1);
                    let a = g.index([x0, y as usize, z as usize]);
                    let b = g.index([x1, y as usize, z as usize]);
                    let (s, e) = (g.start[a] as usize, g.start[b + 1] as usize);
                    strips[n_strips] = (s.max(i + 1), e);
                    n_strips += 1;
                }
            }
            let strips = &strips[..n_strips];
            let ri_skin = ri + self.skin;
            if !push_row_vector(self.vector, pi, ri_skin, strips, self.soa, self.radius, nbr) {
                for &(s, e) in strips {
                    if s >= e {
                        continue;
                    }
                    // slices: no bounds checks in the distance loop; the filter is a
                    // zero-sized no-op unless bonds or clumps exclude pairs
                    for (k, (pj, rj)) in self.pos[s..e].iter().zip(&self.radius[s..e]).enumerate() {
                        let cut = ri_skin + rj;
                        if (pi - *pj).length_squared() < cut * cut {
                            if self.filter.excluded(oi, self.order[s + k]) {
                                continue;
                            }
                            nbr.push((s + k) as u32);
                        }
                    }
                }
            }
            // rows are sorted by j so lookups at the next rebuild can stop early (they come out
            // of the cell scan in increasing order already; the sort only checks)
            sort_row(&mut nbr[row_start..]);
            for &j in &nbr[row_start..] {
                let oj = self.order[j as usize];
                hist.push(find_old(self.old_row, self.old_nbr, self.old_hist, oi, oj));
            }
            row.push(nbr.len() as u32);
        }
    }
}

/// [`super::avx512_scan::push_row`] or [`super::avx2_scan::push_row`] for `kernel` where it
/// exists (the caller checked the CPU); false (nothing done) for the scalar kernel and
/// elsewhere.
#[inline]
pub(super) fn push_row_vector(
    kernel: PairKernel,
    pi: DVec3,
    ri_skin: f64,
    strips: &[(usize, usize)],
    pos: [&[f64]; 3],
    radius: &[f64],
    nbr: &mut Vec<u32>,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: `vector_scan` is only set to a kernel the CPU has
        match kernel {
            PairKernel::Avx512 => unsafe {
                super::avx512_scan::push_row(pi, ri_skin, strips, pos, radius, nbr)
            },
            PairKernel::Avx2 => unsafe {
                super::avx2_scan::push_row(pi, ri_skin, strips, pos, radius, nbr)
            },
            PairKernel::Scalar => return false,
        }
        true
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (kernel, pi, ri_skin, strips, pos, radius, nbr);
        false
    }
}

fn sort_row(nbr: &mut [u32]) {
    // insertion sort: rows are short (about 10 entries) and normally sorted already
    for a in 1..nbr.len() {
        let mut b = a;
        while b > 0 && nbr[b - 1] > nbr[b] {
            nbr.swap(b - 1, b);
            b -= 1;
        }
    }
}

/// History of old pair (oi, oj) if it was in the old list, else the default (fresh contact).
fn find_old<H: Copy + Default>(row: &[u32], nbr: &[u32], hist: &[H], oi: u32, oj: u32) -> H {
    let (a, b) = if oi < oj { (oi, oj) } else { (oj, oi) };
    let a = a as usize;
    if a + 1 >= row.len() {
        return H::default();
    }
    let (s, e) = (row[a] as usize, row[a + 1] as usize);
    for k in s..e {
        let j = nbr[k];
        if j == b {
            return hist[k];
        }
        if j > b {
            break;
        }
    }
    H::default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::particles::Sphere;
    use rand::{Rng, SeedableRng};

    fn cloud(n: usize, seed: u64) -> Particles {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut p = Particles::default();
        for i in 0..n {
            p.push(Sphere {
                id: i as u64,
                pos: DVec3::new(rng.gen(), rng.gen::<f64>() * 0.3, rng.gen::<f64>() * 2.0),
                vel: DVec3::ZERO,
                omega: DVec3::ZERO,
                radius: 0.01 + 0.03 * rng.gen::<f64>(),
                density: 1000.0,
                material: 0,
            });
        }
        p
    }

    fn brute(p: &Particles, skin: f64) -> Vec<(u64, u64)> {
        let mut v = Vec::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let cut = p.radius[i] + p.radius[j] + skin;
                if (p.pos[i] - p.pos[j]).length_squared() < cut * cut {
                    let (a, b) = (p.id[i].min(p.id[j]), p.id[i].max(p.id[j]));
                    v.push((a, b));
                }
            }
        }
        v.sort();
        v
    }

    fn listed(p: &Particles, l: &NeighbourList<u64>) -> Vec<(u64, u64)> {
        let mut v = Vec::new();
        for i in 0..p.len() {
            for k in l.row[i] as usize..l.row[i + 1] as usize {
                let j = l.nbr[k] as usize;
                let (a, b) = (p.id[i].min(p.id[j]), p.id[i].max(p.id[j]));
                v.push((a, b));
            }
        }
        v.sort();
        v
    }

    #[test]
    fn list_equals_brute_force_and_keeps_history() {
        let mut p = cloud(800, 3);
        let skin = 0.005;
        let mut l = NeighbourList::<u64>::new(skin);
        l.partial_rebuilds = false; // every rebuild a full one: the list of the positions now
        let keep = vec![true; p.len()];
        l.rebuild(&mut p, &keep, None);
        assert_eq!(listed(&p, &l), brute(&p, skin));
        // tag every pair's history with a code of its ids, move a little, rebuild, check
        for i in 0..p.len() {
            for k in l.row[i] as usize..l.row[i + 1] as usize {
                let j = l.nbr[k] as usize;
                l.hist[k] = p.id[i].min(p.id[j]) * 100_000 + p.id[i].max(p.id[j]);
            }
        }
        for x in p.pos.iter_mut() {
            x.z += 0.001 * x.x;
        }
        let mut keep = vec![true; p.len()];
        keep[5] = false;
        let dropped = p.id[5];
        l.rebuild(&mut p, &keep, None);
        assert_eq!(p.len(), 799);
        assert!(!p.id.contains(&dropped));
        assert_eq!(listed(&p, &l), brute(&p, skin));
        let mut carried = 0;
        assert_eq!(l.owner.len(), l.nbr.len());
        for i in 0..p.len() {
            for k in l.row[i] as usize..l.row[i + 1] as usize {
                assert_eq!(l.owner[k] as usize, i, "entry {k}");
                let j = l.nbr[k] as usize;
                let code = p.id[i].min(p.id[j]) * 100_000 + p.id[i].max(p.id[j]);
                assert!(l.hist[k] == code || l.hist[k] == 0);
                carried += (l.hist[k] == code) as usize;
            }
        }
        assert!(carried > l.pairs() / 2, "most pairs keep their history");
    }

    #[test]
    fn a_two_thread_rebuild_gives_the_same_list() {
        let team = Team::new().unwrap();
        let skin = 0.005;
        let (mut p1, mut p2) = (cloud(800, 4), cloud(800, 4));
        let (mut l1, mut l2) = (
            NeighbourList::<u64>::new(skin),
            NeighbourList::<u64>::new(skin),
        );
        let keep = vec![true; 800];
        l1.rebuild(&mut p1, &keep, None);
        l2.rebuild(&mut p2, &keep, Some((&team, 300)));
        // tag the histories, move, rebuild again: the carried histories must match too
        for (k, (a, b)) in l1.hist.iter_mut().zip(l2.hist.iter_mut()).enumerate() {
            *a = k as u64 + 1;
            *b = k as u64 + 1;
        }
        for p in [&mut p1, &mut p2] {
            for x in p.pos.iter_mut() {
                x.z += 0.002 * x.x;
            }
        }
        l1.rebuild(&mut p1, &keep, None);
        l2.rebuild(&mut p2, &keep, Some((&team, 300)));
        assert_eq!(l1.row, l2.row);
        assert_eq!(l1.nbr, l2.nbr);
        assert_eq!(l1.hist, l2.hist);
        assert!(l1.hist.iter().any(|&h| h != 0), "histories carried over");
    }

    #[test]
    fn the_vector_distance_tests_build_the_same_list() {
        for kernel in [PairKernel::Avx512, PairKernel::Avx2] {
            if kernel.cpu_supports() {
                same_list_with(kernel);
            } else {
                eprintln!(
                    "NOT MEASURED: this CPU cannot run the {} scan",
                    kernel.name()
                );
            }
        }
    }

    fn same_list_with(kernel: PairKernel) {
        let skin = 0.005;
        let (mut p1, mut p2) = (cloud(1500, 9), cloud(1500, 9));
        let (mut l1, mut l2) = (
            NeighbourList::<u64>::new(skin),
            NeighbourList::<u64>::new(skin),
        );
        l2.vector_scan = kernel;
        // full rebuilds, whose lists are those of the positions now (partial ones with the
        // vector test: `a_partial_rebuild_lists_the_pairs_of_the_references`)
        l1.partial_rebuilds = false;
        l2.partial_rebuilds = false;
        let keep = vec![true; 1500];
        for round in 0..3 {
            l1.rebuild(&mut p1, &keep, None);
            l2.rebuild(&mut p2, &keep, None);
            assert_eq!(l1.row, l2.row, "round {round}");
            assert_eq!(l1.nbr, l2.nbr, "round {round}");
            assert_eq!(l1.hist, l2.hist, "round {round}");
            assert_eq!(listed(&p2, &l2), brute(&p2, skin));
            for (k, (a, b)) in l1.hist.iter_mut().zip(l2.hist.iter_mut()).enumerate() {
                *a = k as u64 + 1;
                *b = k as u64 + 1;
            }
            for p in [&mut p1, &mut p2] {
                for x in p.pos.iter_mut() {
                    x.z += 0.003 * x.x;
                }
            }
        }
        // a dense cluster (every sphere within reach of every other, as with large initial
        // overlaps): rows of hundreds of entries, runs far longer than a vector
        let (mut d1, mut d2) = (cloud(400, 4), cloud(400, 4));
        for p in [&mut d1, &mut d2] {
            for x in p.pos.iter_mut() {
                *x *= 0.005;
            }
        }
        let (mut m1, mut m2) = (
            NeighbourList::<u64>::new(skin),
            NeighbourList::<u64>::new(skin),
        );
        m2.vector_scan = kernel;
        let keep_d = vec![true; 400];
        m1.rebuild(&mut d1, &keep_d, None);
        m2.rebuild(&mut d2, &keep_d, None);
        assert_eq!(m1.nbr, m2.nbr);
        assert_eq!(m2.pairs(), 400 * 399 / 2);
        // on two threads, and with a filter (which turns the vector test off: it has no
        // exclusion check), the lists are the scalar ones too
        let two = Team::new().unwrap();
        l2.rebuild(&mut p2, &keep, Some((&two, 600)));
        l1.rebuild(&mut p1, &keep, None);
        assert_eq!(l1.nbr, l2.nbr);
        struct Every7th;
        impl PairFilter for Every7th {
            fn excluded(&self, i: u32, j: u32) -> bool {
                (i + j).is_multiple_of(7)
            }
        }
        l2.rebuild_filtered(&mut p2, &keep, &Every7th, None);
        l1.rebuild_filtered(&mut p1, &keep, &Every7th, None);
        assert_eq!(l1.nbr, l2.nbr);
        assert!(listed(&p2, &l2).len() < brute(&p2, skin).len());
    }

    /// A partial rebuild lists exactly the pairs whose reference positions are within
    /// r_i + r_j + skin (so every pair within r_i + r_j now), resets the references of the
    /// spheres that moved more than a quarter skin only, and keeps every history of a pair it
    /// keeps; discharged spheres are dropped with the order otherwise kept.
    #[test]
    fn a_partial_rebuild_lists_the_pairs_of_the_references() {
        use rand::Rng;
        let skin = 0.005;
        let mut p = cloud(3000, 5);
        let mut l = NeighbourList::<u64>::new(skin);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        l.rebuild(&mut p, &[true; 3000], None);
        // the same rebuilds on two threads give the same list
        let team = Team::new().unwrap();
        let (mut p2, mut l2) = (p.clone(), NeighbourList::<u64>::new(skin));
        l2.rebuild(&mut p2, &[true; 3000], Some((&team, 1100)));
        // and with the vector distance test for the movers
        let (mut p3, mut l3) = (p.clone(), NeighbourList::<u64>::new(skin));
        match [PairKernel::Avx512, PairKernel::Avx2]
            .into_iter()
            .find(|k| k.cpu_supports())
        {
            Some(k) => l3.vector_scan = k,
            None => eprintln!("NOT MEASURED: this CPU has no vector distance test"),
        }
        l3.rebuild(&mut p3, &[true; 3000], None);
        let code = |p: &Particles, i: usize, j: usize| {
            p.id[i].min(p.id[j]) * 100_000 + p.id[i].max(p.id[j])
        };
        for round in 0..3 {
            let mut before = std::collections::HashSet::new();
            for i in 0..p.len() {
                for k in l.row[i] as usize..l.row[i + 1] as usize {
                    let j = l.nbr[k] as usize;
                    l.hist[k] = code(&p, i, j);
                    before.insert(l.hist[k]);
                }
            }
            let refs_before: Vec<DVec3> = l.build_positions().0.to_vec();
            let ids_before = p.id.clone();
            // one sphere in ten moves 0.3-0.45 skin from its reference, the others less than
            // a fifth of a skin; three are dropped
            for (x, r) in p.pos.iter_mut().zip(&refs_before) {
                let dir = DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
                let d = if rng.gen::<f64>() < 0.1 {
                    0.3 + 0.15 * rng.gen::<f64>()
                } else {
                    0.2 * rng.gen::<f64>()
                };
                *x = *r + dir.normalize() * d * skin;
            }
            let mut keep = vec![true; p.len()];
            for k in [7, 100 + round, 2000] {
                keep[k] = false;
            }
            let partial_before = l.partial_rebuild_count();
            l2.hist.clone_from(&l.hist);
            l3.hist.clone_from(&l.hist);
            p2.pos.clone_from(&p.pos);
            p3.pos.clone_from(&p.pos);
            l.rebuild(&mut p, &keep, None);
            l2.rebuild(&mut p2, &keep, Some((&team, 1100)));
            l3.rebuild(&mut p3, &keep, None);
            for other in [&l2, &l3] {
                assert_eq!(
                    (&l.row, &l.nbr, &l.hist, &l.owner),
                    (&other.row, &other.nbr, &other.hist, &other.owner)
                );
            }
            assert_eq!(l2.partial_rebuild_count(), partial_before + 1);
            assert_eq!(
                l.partial_rebuild_count(),
                partial_before + 1,
                "round {round}"
            );
            let kept: Vec<u64> = (0..keep.len())
                .filter(|&k| keep[k])
                .map(|k| ids_before[k])
                .collect();
            assert_eq!(p.id, kept, "order kept, dropped ones gone");
            // the references: movers' where they are, the others' unchanged
            let refs = l.build_positions().0.to_vec();
            let mut reset = 0;
            for (i, &o) in l.order.iter().enumerate() {
                let (x, r_old) = (p.pos[i], refs_before[o as usize]);
                if (x - r_old).length() > 0.25 * skin {
                    assert_eq!(refs[i], x);
                    reset += 1;
                } else {
                    assert_eq!(refs[i], r_old);
                }
            }
            assert!(reset > 200 && reset < 400, "{reset} movers");
            let mut at_refs = p.clone();
            at_refs.pos = refs;
            assert_eq!(listed(&p, &l), brute(&at_refs, skin), "round {round}");
            let listed_now = listed(&p, &l);
            for pair in brute(&p, 0.0) {
                assert!(listed_now.binary_search(&pair).is_ok(), "{pair:?} touches");
            }
            assert_eq!(l.owner.len(), l.nbr.len());
            let mut carried = 0;
            for i in 0..p.len() {
                for k in l.row[i] as usize..l.row[i + 1] as usize {
                    assert_eq!(l.owner[k] as usize, i);
                    let j = l.nbr[k] as usize;
                    let c = code(&p, i, j);
                    let want = if before.contains(&c) { c } else { 0 };
                    assert_eq!(l.hist[k], want, "entry {k}");
                    carried += (want != 0) as usize;
                }
            }
            assert!(carried > l.pairs() / 2);
        }
        // a full rebuild after MAX_PARTIALS partial ones, and where too many moved
        let full = |l: &NeighbourList<u64>| l.rebuilds - l.partial_rebuild_count();
        let keep = vec![true; p.len()];
        let f0 = full(&l);
        for _ in 0..super::super::partial_rebuild::MAX_PARTIALS {
            p.pos[0].x += 0.3 * skin;
            l.rebuild(&mut p, &keep, None);
        }
        assert_eq!(full(&l), f0 + 1);
        for x in p.pos.iter_mut() {
            x.x += 0.3 * skin;
        }
        l.rebuild(&mut p, &keep, None);
        assert_eq!(full(&l), f0 + 2);
        assert_eq!(listed(&p, &l), brute(&p, skin));
    }

    /// The pairs whose references are within the two scan radii + skin (the scan's own sum).
    fn brute_allowed(p: &Particles, refs: &[DVec3], allow: &[f64], skin: f64) -> Vec<(u64, u64)> {
        let scan_r: Vec<f64> = (0..p.len())
            .map(|i| p.radius[i] + (allow[i] - 0.5 * skin))
            .collect();
        let mut v = Vec::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let cut = scan_r[i] + skin + scan_r[j];
                if (refs[i] - refs[j]).length_squared() < cut * cut {
                    v.push((p.id[i].min(p.id[j]), p.id[i].max(p.id[j])));
                }
            }
        }
        v.sort();
        v
    }

    /// Per-sphere allowances: a fast sphere may go farther before a rebuild, its pairs are
    /// listed farther out, and every pair that touches while each sphere is within its
    /// allowance is listed, after full and partial rebuilds, on one and two threads and with
    /// the vector distance test alike.
    #[test]
    fn allowances_grow_with_speed_and_keep_every_touching_pair_listed() {
        let skin = 0.005;
        let half = 0.5 * skin;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
        let mut p = cloud(3000, 9);
        // a third fast (allowance at the cap), a third in between, a third at rest
        let t_a = 0.01;
        for v in p.vel.iter_mut() {
            let dir = (DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5).normalize();
            let speed = match rng.gen_range(0..3) {
                0 => 10.0 * MAX_ALLOWANCE * half / t_a,
                1 => (1.0 + rng.gen::<f64>()) * half / t_a,
                _ => 0.0,
            };
            *v = dir * speed;
        }
        let team = Team::new().unwrap();
        let mut lists: Vec<(Particles, NeighbourList<u64>)> = (0..3)
            .map(|_| (p.clone(), NeighbourList::<u64>::new(skin)))
            .collect();
        if let Some(k) = [PairKernel::Avx512, PairKernel::Avx2]
            .into_iter()
            .find(|k| k.cpu_supports())
        {
            lists[2].1.vector_scan = k;
        }
        let keep = vec![true; p.len()];
        for (q, l) in lists.iter_mut() {
            l.allowance_time = t_a;
            l.rebuild(q, &keep, None);
        }
        let (q, l) = &lists[0];
        assert!(l.wide_allowances());
        for (a, v) in l.allowances().iter().zip(&q.vel) {
            assert_eq!(*a, allowance(v.length(), t_a, half));
            assert!(*a >= half && *a <= MAX_ALLOWANCE * half);
        }
        let at_cap = l
            .allowances()
            .iter()
            .filter(|a| **a == MAX_ALLOWANCE * half)
            .count();
        assert!(at_cap > 800, "{at_cap} at the cap");
        assert_eq!(listed(q, l), brute_allowed(q, &q.pos, l.allowances(), skin));
        assert!(
            listed(q, l).len() > brute(q, skin).len(),
            "fast spheres list more"
        );
        let mut partial_seen = 0;
        for round in 0..4 {
            let (q, l) = &lists[0];
            let (refs, allow) = (l.build_positions().0.to_vec(), l.allowances().to_vec());
            // every sphere just within its allowance: no rebuild due, every touching pair listed
            let mut within = q.clone();
            for ((x, r), a) in within.pos.iter_mut().zip(&refs).zip(&allow) {
                let dir = (DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5).normalize();
                *x = *r + dir * (0.999 * a * rng.gen::<f64>().sqrt());
            }
            assert!(!l.needs_rebuild(&within.pos), "round {round}");
            let now = listed(q, l);
            for pair in brute(&within, 0.0) {
                assert!(
                    now.binary_search(&pair).is_ok(),
                    "{pair:?} touches, round {round}"
                );
            }
            // from the references, one sphere in twelve moves past half its allowance (a
            // mover), one a bit farther than its allowance; the list is rebuilt (in part) on
            // all three
            let mut moved = refs.clone();
            for ((x, r), a) in moved.iter_mut().zip(&refs).zip(&allow) {
                if rng.gen::<f64>() < 1.0 / 12.0 {
                    let dir = (DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5).normalize();
                    *x = *r + dir * (0.6 + 0.35 * rng.gen::<f64>()) * a;
                }
            }
            let far = round * 97 % moved.len();
            moved[far] = refs[far] + DVec3::X * (1.01 * allow[far]);
            assert!(l.needs_rebuild(&moved));
            for (k, (q, l)) in lists.iter_mut().enumerate() {
                q.pos.clone_from(&moved);
                let team = (k == 1).then_some((&team, 1200));
                l.rebuild(q, &keep, team);
            }
            let (q, l) = &lists[0];
            for (oq, ol) in &lists[1..] {
                assert_eq!((&l.row, &l.nbr, &l.owner), (&ol.row, &ol.nbr, &ol.owner));
                assert_eq!(l.allowances(), ol.allowances());
                assert_eq!(q.id, oq.id);
            }
            partial_seen = l.partial_rebuild_count();
            let refs = l.build_positions().0;
            assert_eq!(
                listed(q, l),
                brute_allowed(q, refs, l.allowances(), skin),
                "round {round}"
            );
        }
        assert_eq!(partial_seen, 4, "every rebuild after the first in part");
    }

    #[test]
    fn rebuild_trigger_is_half_skin() {
        let mut p = cloud(10, 1);
        let mut l = NeighbourList::<()>::new(0.01);
        l.rebuild(&mut p, &[true; 10], None);
        p.pos[3].x += 0.0049;
        assert!(!l.needs_rebuild(&p.pos));
        p.pos[3].x += 0.0002;
        assert!(l.needs_rebuild(&p.pos));
    }
}
