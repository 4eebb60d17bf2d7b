//! Broad phase for walls: a bounded uniform grid over the meshes' bounding box, each cell
//! listing the triangles that intersect it (cell inflated by a margin).

use glam::DVec3;

use crate::geometry::error::GeometryError;
use crate::geometry::mesh::TriMesh;

/// Reference to triangle `tri` of mesh `mesh` (indices into the slice the grid was built from).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct TriRef {
    pub mesh: u32,
    pub tri: u32,
}

/// Upper bound on the number of cells; the cell size is enlarged to respect it.
pub const MAX_CELLS: usize = 1 << 22;

/// Uniform grid of triangles.
///
/// Guarantee: [`TriangleGrid::query`] returns every triangle of an active mesh whose distance
/// to `center` is <= `radius + margin` (proof: such a triangle has a point q within
/// `radius + margin`; the point s on the segment centre-q at distance <= radius lies in the
/// query box and within `margin` of q, so the cell containing s, inflated by `margin`, meets
/// the triangle and lists it). It may return more (a superset; run the narrow phase). The grid
/// is built for fixed meshes: rebuild after moving a mesh.
#[derive(Debug, Clone)]
pub struct TriangleGrid {
    origin: DVec3,
    cell: f64,
    margin: f64,
    dims: [usize; 3],
    /// CSR: entries of cell c are `entries[cell_start[c]..cell_start[c+1]]` (global ids).
    cell_start: Vec<u32>,
    entries: Vec<u32>,
    refs: Vec<TriRef>,
    mesh_active: Vec<bool>,
    stamp: Vec<u32>,
    generation: u32,
}

impl TriangleGrid {
    /// Builds the grid. `cell_size` (m, finite > 0; typically ~ the largest particle diameter)
    /// is enlarged if the grid would exceed [`MAX_CELLS`]; `margin` (m, finite >= 0) inflates
    /// each cell when binning. Triangles are binned by an exact triangle/box separating-axis
    /// test (Akenine-Möller 2001, "Fast 3D triangle-box overlap testing", J. Graphics Tools
    /// 6(1):29-33), with the box grown by a relative 1e-9 against round-off misses.
    pub fn new(meshes: &[TriMesh], cell_size: f64, margin: f64) -> Result<Self, GeometryError> {
        let bad = |field: &str, expected: &str, got: f64| GeometryError::InvalidParameter {
            field: field.into(),
            expected: expected.into(),
            got: got.to_string(),
        };
        if !(cell_size.is_finite() && cell_size > 0.0) {
            return Err(bad("cell_size", "a finite length > 0 m", cell_size));
        }
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(bad("margin", "a finite length >= 0 m", margin));
        }
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        let mut refs = Vec::new();
        for (mi, m) in meshes.iter().enumerate() {
            let (a, b) = m.bounding_box();
            lo = lo.min(a);
            hi = hi.max(b);
            refs.extend((0..m.triangles.len() as u32).map(|t| TriRef {
                mesh: mi as u32,
                tri: t,
            }));
        }
        if refs.is_empty() {
            // No triangles: a 1-cell grid that never returns anything.
            lo = DVec3::ZERO;
            hi = DVec3::ZERO;
        }
        let pad = margin + 1e-9 * (hi - lo).max_element() + 1e-12;
        lo -= DVec3::splat(pad);
        hi += DVec3::splat(pad);
        let ext = hi - lo;
        let mut cell = cell_size;
        let dims_for = |c: f64| {
            [
                ((ext.x / c).ceil() as usize).max(1),
                ((ext.y / c).ceil() as usize).max(1),
                ((ext.z / c).ceil() as usize).max(1),
            ]
        };
        let mut dims = dims_for(cell);
        while dims.iter().map(|&d| d as f64).product::<f64>() > MAX_CELLS as f64 {
            cell *= 1.25;
            dims = dims_for(cell);
        }
        let ncell = dims[0] * dims[1] * dims[2];

        let mut pairs: Vec<(u32, u32)> = Vec::new();
        let half = DVec3::splat(0.5 * cell + margin) * (1.0 + 1e-9);
        for (g, r) in refs.iter().enumerate() {
            let tri = meshes[r.mesh as usize].triangle(r.tri as usize);
            let tlo = tri[0].min(tri[1]).min(tri[2]) - DVec3::splat(margin);
            let thi = tri[0].max(tri[1]).max(tri[2]) + DVec3::splat(margin);
            let (c0, c1) = (cell_of(tlo, lo, cell, dims), cell_of(thi, lo, cell, dims));
            for k in c0[2]..=c1[2] {
                for j in c0[1]..=c1[1] {
                    for i in c0[0]..=c1[0] {
                        let centre = lo + (DVec3::new(i as f64, j as f64, k as f64) + 0.5) * cell;
                        if tri_box_overlap(centre, half, tri) {
                            pairs.push(((i + dims[0] * (j + dims[1] * k)) as u32, g as u32));
                        }
                    }
                }
            }
        }
        let mut cell_start = vec![0u32; ncell + 1];
        for &(c, _) in &pairs {
            cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            cell_start[c + 1] += cell_start[c];
        }
        let mut fill = cell_start.clone();
        let mut entries = vec![0u32; pairs.len()];
        for &(c, g) in &pairs {
            entries[fill[c as usize] as usize] = g;
            fill[c as usize] += 1;
        }
        Ok(TriangleGrid {
            origin: lo,
            cell,
            margin,
            dims,
            cell_start,
            entries,
            stamp: vec![0; refs.len()],
            refs,
            mesh_active: vec![true; meshes.len()],
            generation: 0,
        })
    }

    /// Cell size actually used (m), >= the requested one.
    pub fn cell_size(&self) -> f64 {
        self.cell
    }

    /// Binning margin (m).
    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// Grid dimensions (cells per axis).
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Enables/disables a mesh (e.g. the gate when it opens); inactive meshes are skipped by
    /// queries. Error if `mesh` is out of range.
    pub fn set_mesh_active(&mut self, mesh: usize, active: bool) -> Result<(), GeometryError> {
        let n = self.mesh_active.len();
        match self.mesh_active.get_mut(mesh) {
            Some(a) => {
                *a = active;
                Ok(())
            }
            None => Err(GeometryError::InvalidParameter {
                field: "mesh".into(),
                expected: format!("a mesh index < {n}"),
                got: mesh.to_string(),
            }),
        }
    }

    /// Whether `mesh` is active (false if out of range).
    pub fn is_mesh_active(&self, mesh: usize) -> bool {
        self.mesh_active.get(mesh).copied().unwrap_or(false)
    }

    #[inline]
    fn cell_range(&self, center: DVec3, radius: f64) -> Option<([usize; 3], [usize; 3])> {
        if !(center.is_finite() && radius.is_finite() && radius >= 0.0) {
            return None;
        }
        let (qlo, qhi) = (center - DVec3::splat(radius), center + DVec3::splat(radius));
        let glo = self.origin;
        let ghi = self.origin
            + DVec3::new(
                self.dims[0] as f64,
                self.dims[1] as f64,
                self.dims[2] as f64,
            ) * self.cell;
        if qhi.cmplt(glo).any() || qlo.cmpgt(ghi).any() {
            return None;
        }
        Some((
            cell_of(qlo, self.origin, self.cell, self.dims),
            cell_of(qhi, self.origin, self.cell, self.dims),
        ))
    }

    /// Candidate triangles for a sphere; `out` is cleared, then filled with each candidate
    /// once (order: by cell, then insertion). Duplicates across cells are removed with a
    /// per-triangle stamp (no allocation beyond `out`'s growth). Nothing for a sphere that does
    /// not reach the grid box or for non-finite input.
    pub fn query(&mut self, center: DVec3, radius: f64, out: &mut Vec<TriRef>) {
        out.clear();
        let Some((c0, c1)) = self.cell_range(center, radius) else {
            return;
        };
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.generation = 1;
        }
        let gen = self.generation;
        for k in c0[2]..=c1[2] {
            for j in c0[1]..=c1[1] {
                let row = self.dims[0] * (j + self.dims[1] * k);
                for i in c0[0]..=c1[0] {
                    let c = row + i;
                    for &g in
                        &self.entries[self.cell_start[c] as usize..self.cell_start[c + 1] as usize]
                    {
                        let r = self.refs[g as usize];
                        if self.stamp[g as usize] != gen && self.mesh_active[r.mesh as usize] {
                            self.stamp[g as usize] = gen;
                            out.push(r);
                        }
                    }
                }
            }
        }
    }

    /// [`TriangleGrid::query`] with radius 0, which reads one cell: the triangles listed by
    /// the cell holding `center` (every triangle within `margin` of it, each once, in
    /// insertion order), without the duplicate stamps. `out` is cleared first.
    pub fn query_point(&self, center: DVec3, out: &mut Vec<TriRef>) {
        out.clear();
        let Some((c, _)) = self.cell_range(center, 0.0) else {
            return;
        };
        let c = c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2]);
        let cell = &self.entries[self.cell_start[c] as usize..self.cell_start[c + 1] as usize];
        for &g in cell {
            let r = self.refs[g as usize];
            if self.mesh_active[r.mesh as usize] {
                out.push(r);
            }
        }
    }

    /// Same candidates as [`TriangleGrid::query`] but through `&self` (usable from several
    /// threads): `out` is cleared, filled, then sorted by (mesh, tri) and deduplicated.
    pub fn query_shared(&self, center: DVec3, radius: f64, out: &mut Vec<TriRef>) {
        out.clear();
        let Some((c0, c1)) = self.cell_range(center, radius) else {
            return;
        };
        for k in c0[2]..=c1[2] {
            for j in c0[1]..=c1[1] {
                let row = self.dims[0] * (j + self.dims[1] * k);
                for i in c0[0]..=c1[0] {
                    let c = row + i;
                    for &g in
                        &self.entries[self.cell_start[c] as usize..self.cell_start[c + 1] as usize]
                    {
                        let r = self.refs[g as usize];
                        if self.mesh_active[r.mesh as usize] {
                            out.push(r);
                        }
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

/// Cell index of point p, clamped into the grid.
#[inline]
fn cell_of(p: DVec3, origin: DVec3, cell: f64, dims: [usize; 3]) -> [usize; 3] {
    let q = (p - origin) / cell;
    let f = |x: f64, n: usize| -> usize {
        // Clamp in f64 before the cast so huge/negative values map to the border cells; on
        // [0, n - 1] the cast truncates, which is floor there (and NaN casts to 0 either way),
        // without a call to floor
        x.clamp(0.0, (n - 1) as f64) as usize
    };
    [f(q.x, dims[0]), f(q.y, dims[1]), f(q.z, dims[2])]
}

/// Triangle / axis-aligned box overlap by the separating axis theorem (13 axes: 3 box
/// normals, the triangle normal, 9 edge cross products), Akenine-Möller (2001).
pub fn tri_box_overlap(center: DVec3, half: DVec3, tri: [DVec3; 3]) -> bool {
    let v = [tri[0] - center, tri[1] - center, tri[2] - center];
    // Box face normals = AABB overlap.
    let tmin = v[0].min(v[1]).min(v[2]);
    let tmax = v[0].max(v[1]).max(v[2]);
    if tmin.cmpgt(half).any() || tmax.cmplt(-half).any() {
        return false;
    }
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    let sep = |a: DVec3| -> bool {
        let p0 = a.dot(v[0]);
        let p1 = a.dot(v[1]);
        let p2 = a.dot(v[2]);
        let r = half.dot(a.abs());
        p0.min(p1).min(p2) > r || p0.max(p1).max(p2) < -r
    };
    if sep(e[0].cross(e[1])) {
        return false;
    }
    for ei in e {
        for u in [DVec3::X, DVec3::Y, DVec3::Z] {
            if sep(ei.cross(u)) {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::closest::closest_point_on_triangle;
    use crate::geometry::vfunnel::VFunnel;
    use rand::{Rng, SeedableRng};

    fn brute(meshes: &[TriMesh], active: &[bool], c: DVec3, r: f64) -> Vec<TriRef> {
        let mut v = Vec::new();
        for (mi, m) in meshes.iter().enumerate() {
            if !active[mi] {
                continue;
            }
            for t in 0..m.triangles.len() {
                let [a, b, cc] = m.triangle(t);
                if closest_point_on_triangle(c, a, b, cc).0.distance(c) <= r {
                    v.push(TriRef {
                        mesh: mi as u32,
                        tri: t as u32,
                    });
                }
            }
        }
        v
    }

    #[test]
    fn query_matches_brute_force_on_funnel() {
        let f = VFunnel {
            extension_height: 0.02,
            ..VFunnel::default()
        };
        let meshes = vec![f.walls_mesh().unwrap(), f.gate_mesh().unwrap()];
        let margin = 0.0005;
        let mut g = TriangleGrid::new(&meshes, 0.004, margin).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut out = Vec::new();
        let mut out2 = Vec::new();
        let mut nonempty = 0;
        for it in 0..3000 {
            if it == 1500 {
                g.set_mesh_active(1, false).unwrap();
            }
            let active = [true, g.is_mesh_active(1)];
            let c = DVec3::new(
                rng.gen_range(-0.16..0.16),
                rng.gen_range(-0.03..0.03),
                rng.gen_range(-0.02..0.32),
            );
            let r = rng.gen_range(0.0005..0.006);
            g.query(c, r, &mut out);
            // No duplicates.
            let mut s = out.clone();
            s.sort_unstable();
            s.dedup();
            assert_eq!(s.len(), out.len());
            g.query_shared(c, r, &mut out2);
            assert_eq!(s, out2);
            // one cell: the radius-0 query, candidate for candidate and in its order
            g.query(c, 0.0, &mut out2);
            let mut point = Vec::new();
            g.query_point(c, &mut point);
            assert_eq!(point, out2);
            // Superset of the exact set within r + margin; exact narrow-phase set equal.
            let exact = brute(&meshes, &active, c, r + margin);
            for t in &exact {
                assert!(s.binary_search(t).is_ok(), "missed {t:?} at {c:?} r={r}");
            }
            let within_r: Vec<TriRef> = s
                .iter()
                .copied()
                .filter(|t| {
                    let [a, b, cc] = meshes[t.mesh as usize].triangle(t.tri as usize);
                    closest_point_on_triangle(c, a, b, cc).0.distance(c) <= r
                })
                .collect();
            assert_eq!(within_r, brute(&meshes, &active, c, r));
            assert!(out.iter().all(|t| active[t.mesh as usize]));
            nonempty += (!exact.is_empty()) as usize;
        }
        // The sampling must actually hit walls often (walls are everywhere within 3 cm).
        assert!(nonempty > 300, "{nonempty}");
        // Far outside: nothing.
        g.query(DVec3::new(10.0, 0.0, 0.0), 0.01, &mut out);
        assert!(out.is_empty());
        assert!(g.set_mesh_active(5, true).is_err());
    }

    #[test]
    fn large_triangles_and_bad_params() {
        // Two small triangles 100 m apart with 1 mm cells: the cell cap kicks in (the cell
        // grows to ~6 cm), queries still find exactly what is near.
        let v = DVec3::new;
        let m = TriMesh::from_triangles(
            "far",
            &[
                [v(0., 0., 0.), v(0.01, 0., 0.), v(0., 0.01, 0.)],
                [
                    v(100., 100., 100.),
                    v(100.01, 100., 100.),
                    v(100., 100.01, 100.),
                ],
            ],
            0.0,
        )
        .unwrap();
        let mut g = TriangleGrid::new(std::slice::from_ref(&m), 0.001, 0.0).unwrap();
        assert!(g.dims().iter().product::<usize>() <= MAX_CELLS);
        assert!(g.cell_size() > 0.001);
        let mut out = Vec::new();
        g.query(v(0.001, 0.001, 0.0005), 0.001, &mut out);
        assert_eq!(out, vec![TriRef { mesh: 0, tri: 0 }]);
        g.query(v(100.001, 100.001, 100.0), 0.001, &mut out);
        assert_eq!(out, vec![TriRef { mesh: 0, tri: 1 }]);
        g.query(v(50.0, 50.0, 50.0), 0.001, &mut out);
        assert!(out.is_empty());
        assert!(TriangleGrid::new(std::slice::from_ref(&m), 0.0, 0.0).is_err());
        assert!(TriangleGrid::new(&[m], 1.0, f64::NAN).is_err());
        let mut e = TriangleGrid::new(&[], 1.0, 0.0).unwrap();
        e.query(DVec3::ZERO, 1.0, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn tri_box_cases() {
        let v = DVec3::new;
        let t = [v(0., 0., 0.), v(1., 0., 0.), v(0., 1., 0.)];
        let h = DVec3::splat(0.1);
        assert!(tri_box_overlap(v(0.2, 0.2, 0.05), h, t));
        assert!(!tri_box_overlap(v(0.2, 0.2, 0.15), h, t));
        // Inside the AABB of the triangle but beyond the hypotenuse: separated by an edge axis.
        assert!(!tri_box_overlap(v(0.8, 0.8, 0.0), h, t));
        assert!(tri_box_overlap(v(0.55, 0.55, 0.0), h, t));
    }
}
