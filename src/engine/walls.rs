//! Walls: triangle meshes (binned in a grid) and infinite planes, per-particle candidate lists
//! rebuilt with the neighbour list, and particle–wall contact history keyed by (particle, face
//! group) so that a sphere sliding across a flat wall made of several triangles keeps it. The
//! spheres whose row is one triangle deep in its face keep their contact in a face slot
//! ([`super::face_slots`]) instead of the per-step contact list.

use super::face_slots::{FaceSlots, SlotsPart};
use super::team::Team;
use crate::geometry::closest::{closest_point_on_triangle, Feature};
use crate::geometry::contact::{face_depth, sphere_mesh_contacts_in_faces, FacePlane, WallHit};
use crate::geometry::mesh::TriMesh;
use crate::geometry::tri_grid::{TriRef, TriangleGrid};
use glam::DVec3;
use std::time::Instant;

/// An infinite plane through `point`; particles are on the side `normal` points to.
#[derive(Debug, Clone, Copy)]
pub struct Plane {
    pub point: DVec3,
    pub normal: DVec3,
    pub gate: bool,
    pub active: bool,
}

/// One particle–wall contact and its history. `key` identifies the wall surface: a face group
/// of a mesh (offset so keys are unique across meshes) or a plane (`PLANE_KEY | index`).
#[derive(Debug, Clone, Copy)]
pub struct WallContact<H> {
    pub particle: u32,
    pub key: u32,
    /// overlap at this step (m), kept for the watchdog and the energy balance
    pub overlap: f64,
    pub hist: H,
}

const PLANE_KEY: u32 = 1 << 31;

/// A contact found this step, before the force law.
#[derive(Debug, Clone, Copy)]
pub struct WallTouch {
    pub key: u32,
    /// unit, from the wall to the sphere centre
    pub normal: DVec3,
    pub overlap: f64,
}

#[derive(Debug)]
pub struct WallSet<H: Copy + Default> {
    pub meshes: Vec<TriMesh>,
    pub mesh_is_gate: Vec<bool>,
    mesh_active: Vec<bool>,
    group_offset: Vec<u32>,
    grid: Option<TriangleGrid>,
    pub planes: Vec<Plane>,
    cand_row: Vec<u32>,
    cand: Vec<TriRef>,
    /// per candidate: its plane, if the centre's projection stays inside the triangle until the
    /// next rebuild
    cand_in_face: Vec<Option<FacePlane>>,
    /// per candidate: its history key (face group offset by the mesh's)
    cand_key: Vec<u32>,
    /// per candidate: the [`face_depth`] of `built_at` in the triangle (m) if the row found its
    /// closest point in the face, else 0 (an upper bound of it there); a carried row's face
    /// regions are read from it where the motion since settles them ([`carried_face`])
    cand_depth: Vec<f64>,
    /// m: what [`carried_face`] allows for the round-off of a face depth and of a distance
    /// (1e-9 of the walls' largest coordinate + 1 m: some orders of magnitude above it)
    depth_slack: f64,
    /// per particle: its centre when its candidate row was built (m), and its allowance then
    /// (m; the row reaches radius + twice that)
    built_at: Vec<DVec3>,
    built_allow: Vec<f64>,
    /// the rows of the last rebuild, per old particle index (kept rows are copied from here)
    old: OldRows,
    /// set when the walls changed (a gate opened): the next rebuild queries every sphere
    rows_stale: bool,
    /// how many rows the last rebuild carried over instead of querying
    rows_carried: usize,
    /// the particles with at least one candidate triangle, increasing
    with_cand: Vec<u32>,
    /// those of them without a face slot: the general path's
    with_general: Vec<u32>,
    /// the spheres whose row is one candidate deep in its face, with their contact history
    /// (scenes without planes; [`super::face_slots`])
    slots: FaceSlots<H>,
    /// contacts of the current step, sorted by particle: those of the particles below
    /// `contacts_split` here, the rest in `contacts_b` (a split pass leaves each thread's
    /// contacts where it wrote them: joining them would move the second thread's to the first
    /// thread's core and back at every step)
    contacts: Vec<WallContact<H>>,
    prev: Vec<WallContact<H>>,
    hits: Vec<WallHit>,
    // the second thread's output and scratch in a split pass
    contacts_b: Vec<WallContact<H>>,
    prev_b: Vec<WallContact<H>>,
    contacts_split: usize,
    hits_b: Vec<WallHit>,
    query: Vec<TriRef>,
    /// the worker's rows and query scratch in a rebuild on two threads
    rows_b: OldRows,
    query_b: Vec<TriRef>,
    /// the fraction of the particles whose rows this thread builds in a rebuild on two threads
    /// (the worker builds the rest, then runs the caller's other work: see `rebuild_on`)
    first_share: f64,
    new_of_old: Vec<u32>,
}

/// True when a wall candidate row built at `built` still serves, until the next rebuild, a
/// sphere whose reference position is `x_ref` ([`WallSet::rebuild`]): |x_ref − built| <
/// skin/2. After a full list rebuild the reference is the centre itself.
#[inline]
fn carry_row(built: DVec3, x_ref: DVec3, half_skin: f64) -> bool {
    built.distance_squared(x_ref) < half_skin * half_skin
}

/// The plane of triangle `tri` (vertices `abc`) of `m` if the projection of `p` lies more than
/// `skin` deep inside it (then it stays inside while the centre moves less than a skin, and the
/// contact is a plane contact), with the depth (m). Fresh and carried rows mark their face
/// regions by this test alone.
fn deep_face(
    m: &TriMesh,
    tri: usize,
    abc: [DVec3; 3],
    p: DVec3,
    skin: f64,
) -> (Option<FacePlane>, f64) {
    let [a, b, c] = abc;
    let depth = face_depth(p, a, b, c, m.normals[tri]);
    ((depth > skin).then(|| FacePlane::of(m, tri)), depth)
}

/// [`deep_face`]'s plane for a carried row's candidate, whose centre `p` is `moved` (m) from
/// where the row was built, with `depth` there (m; an upper bound where the row found no face
/// closest point): the face depth is 1-Lipschitz in the centre (the in-plane distance to an
/// edge line, the smallest of three), so it lies within `moved` of `depth`, and where that
/// interval, widened by `slack` for the round-off, lies wholly above or below `skin` the
/// test's answer is known without computing it (three square roots and three divisions).
/// Same answer as [`deep_face`] at `p`, bit for bit.
#[inline]
fn carried_face(
    m: &TriMesh,
    tri: usize,
    p: DVec3,
    depth: f64,
    moved: f64,
    skin: f64,
    slack: f64,
) -> Option<FacePlane> {
    if depth - moved > skin + slack {
        Some(FacePlane::of(m, tri))
    } else if depth + moved < skin - slack {
        None
    } else {
        deep_face(m, tri, m.triangle(tri), p, skin).0
    }
}

/// Candidate rows in buffers of their own: those of the last rebuild (see
/// [`WallSet::rebuild`]), indexed by the particle indices before the re-ordering, or the
/// worker's range of a rebuild on two threads.
#[derive(Debug, Default)]
struct OldRows {
    row: Vec<u32>,
    cand: Vec<TriRef>,
    in_face: Vec<Option<FacePlane>>,
    key: Vec<u32>,
    depth: Vec<f64>,
    built_at: Vec<DVec3>,
    built_allow: Vec<f64>,
}

/// Candidate rows being written, for a range of particles: per particle its candidates' end
/// offset in `row` (a range's own rows start at its first candidate, offset 0), and per
/// candidate its triangle, face plane, history key and face depth; per particle `built_at`.
struct Rows<'a> {
    row: &'a mut Vec<u32>,
    cand: &'a mut Vec<TriRef>,
    in_face: &'a mut Vec<Option<FacePlane>>,
    key: &'a mut Vec<u32>,
    depth: &'a mut Vec<f64>,
    built_at: &'a mut Vec<DVec3>,
    /// per particle: its allowance when its row was built (the row reaches twice as far)
    built_allow: &'a mut Vec<f64>,
}

impl Rows<'_> {
    fn clear(&mut self) {
        self.row.clear();
        self.cand.clear();
        self.in_face.clear();
        self.key.clear();
        self.depth.clear();
        self.built_at.clear();
        self.built_allow.clear();
    }

    /// Appends the rows of the next range (built with their own offsets from 0).
    fn append(&mut self, next: &Rows<'_>) {
        let base = self.cand.len() as u32;
        self.row.extend(next.row.iter().map(|r| r + base));
        self.cand.extend_from_slice(next.cand);
        self.in_face.extend_from_slice(next.in_face);
        self.key.extend_from_slice(next.key);
        self.depth.extend_from_slice(next.depth);
        self.built_at.extend_from_slice(next.built_at);
        self.built_allow.extend_from_slice(next.built_allow);
    }
}

/// What a rebuild builds the candidate rows from (read by both threads).
struct RowSource<'a> {
    meshes: &'a [TriMesh],
    group_offset: &'a [u32],
    old: &'a OldRows,
    /// the old rows may be carried (no gate opened, same particles before the re-ordering)
    reuse: bool,
    pos: &'a [DVec3],
    radius: &'a [f64],
    refs: &'a [DVec3],
    order: &'a [u32],
    n_old: usize,
    /// per particle: how far it may go from its reference before the next rebuild (m)
    allow: &'a [f64],
    slack: f64,
}

impl RowSource<'_> {
    /// Pushes the rows of the particles `range` to `out` (see [`WallSet::rebuild`]): carried
    /// over where they still serve, else from `query(centre, radius + skin, triangles)`, the
    /// grid's candidates. Returns how many were carried.
    fn fill(
        &self,
        range: std::ops::Range<usize>,
        out: &mut Rows<'_>,
        found: &mut Vec<TriRef>,
        mut query: impl FnMut(DVec3, f64, &mut Vec<TriRef>),
    ) -> usize {
        let (old, meshes) = (self.old, self.meshes);
        let mut carried = 0;
        for i in range {
            let (p, r, a) = (&self.pos[i], self.radius[i], self.allow[i]);
            // the row's triangles serve while the centre is within twice the allowance it was
            // built with; until the next rebuild the centre stays within `a` of its reference
            // (for allowances of skin/2: a skin, and a reference within skin/2 of the build)
            let o = self.order[i] as usize;
            let carry = |o: usize| {
                let room = 2.0 * old.built_allow[o] - a;
                room > 0.0 && carry_row(old.built_at[o], self.refs[i], room)
            };
            // the face regions of rows that serve until the next rebuild: more than twice the
            // allowance deep (the centre moves less than 1.5 a from where it is now)
            let skin = 2.0 * a;
            if self.reuse && o < self.n_old && carry(o) {
                let (s, e) = (old.row[o] as usize, old.row[o + 1] as usize);
                // most rows are empty (the spheres away from the walls): nothing to copy
                if s < e {
                    out.cand.extend_from_slice(&old.cand[s..e]);
                    out.key.extend_from_slice(&old.key[s..e]);
                    out.depth.extend_from_slice(&old.depth[s..e]);
                    // the face regions from the centre now, as a fresh row has them: which
                    // contacts take the plane's formula must not depend on the row's age
                    let moved = p.distance(old.built_at[o]);
                    for (t, &depth) in old.cand[s..e].iter().zip(&old.depth[s..e]) {
                        let m = &meshes[t.mesh as usize];
                        let face =
                            carried_face(m, t.tri as usize, *p, depth, moved, skin, self.slack);
                        out.in_face.push(face);
                    }
                }
                out.built_at.push(old.built_at[o]);
                out.built_allow.push(old.built_allow[o]);
                out.row.push(out.cand.len() as u32);
                carried += 1;
                continue;
            }
            out.built_at.push(*p);
            out.built_allow.push(a);
            let reach = r + skin;
            query(*p, reach, found);
            // keep the triangles within reach (the grid gives every triangle of the cells
            // the sphere's box touches, some of them out of reach) and mark those whose
            // face region holds the centre's projection more than a skin deep: their
            // contact is a plane contact while the row serves (see above)
            for t in found.iter() {
                let m = &meshes[t.mesh as usize];
                let tri = t.tri as usize;
                let [a, b, c] = m.triangle(tri);
                let (q, feature) = closest_point_on_triangle(*p, a, b, c);
                if p.distance_squared(q) < reach * reach {
                    out.cand.push(*t);
                    let (face, depth) = match feature {
                        Feature::Face => deep_face(m, tri, [a, b, c], *p, skin),
                        _ => (None, 0.0),
                    };
                    out.in_face.push(face);
                    out.depth.push(depth);
                    out.key
                        .push(self.group_offset[t.mesh as usize] + m.face_group[tri]);
                }
            }
            out.row.push(out.cand.len() as u32);
        }
        carried
    }
}

impl<H: Copy + Default> WallSet<H> {
    /// `cell` is the grid cell size for the triangles (m), about a particle diameter or more;
    /// `reach` (m, >= 0) the largest radius + skin of the particles. Each cell then lists every
    /// triangle within `reach` of it, so that a candidate query at a rebuild reads the one cell
    /// holding the centre (a sphere whose radius + skin exceeds `reach` queries its whole box).
    pub fn new(
        meshes: Vec<TriMesh>,
        mesh_is_gate: Vec<bool>,
        planes: Vec<Plane>,
        cell: f64,
        reach: f64,
    ) -> Result<Self, crate::geometry::error::GeometryError> {
        let mut group_offset = Vec::with_capacity(meshes.len());
        let mut off = 0u32;
        for m in &meshes {
            group_offset.push(off);
            off += m.face_group.iter().copied().max().map_or(0, |g| g + 1);
        }
        let grid = if meshes.is_empty() {
            None
        } else {
            Some(TriangleGrid::new(&meshes, cell, reach)?)
        };
        let n = meshes.len();
        let extent = meshes
            .iter()
            .flat_map(|m| &m.vertices)
            .map(|v| v.abs().max_element())
            .fold(0.0, f64::max);
        Ok(WallSet {
            meshes,
            mesh_is_gate,
            mesh_active: vec![true; n],
            group_offset,
            grid,
            planes,
            cand_row: vec![0],
            cand: Vec::new(),
            cand_in_face: Vec::new(),
            cand_key: Vec::new(),
            cand_depth: Vec::new(),
            depth_slack: 1e-9 * (1.0 + extent),
            built_at: Vec::new(),
            built_allow: Vec::new(),
            old: OldRows::default(),
            rows_stale: true,
            rows_carried: 0,
            with_cand: Vec::new(),
            with_general: Vec::new(),
            slots: FaceSlots::default(),
            contacts: Vec::new(),
            prev: Vec::new(),
            hits: Vec::new(),
            contacts_b: Vec::new(),
            prev_b: Vec::new(),
            contacts_split: usize::MAX,
            hits_b: Vec::new(),
            query: Vec::new(),
            rows_b: OldRows::default(),
            query_b: Vec::new(),
            first_share: 0.5,
            new_of_old: Vec::new(),
        })
    }

    /// Removes (deactivates) the gate meshes and planes. Returns true if anything changed.
    pub fn open_gate(&mut self) -> bool {
        let mut changed = false;
        for (m, is_gate) in self.mesh_is_gate.iter().enumerate() {
            if *is_gate && self.mesh_active[m] {
                self.mesh_active[m] = false;
                if let Some(g) = self.grid.as_mut() {
                    // index is valid by construction
                    let _ = g.set_mesh_active(m, false);
                }
                changed = true;
            }
        }
        for p in self.planes.iter_mut().filter(|p| p.gate && p.active) {
            p.active = false;
            changed = true;
        }
        self.rows_stale |= changed;
        self.slots.deactivate(&self.mesh_active);
        changed
    }

    pub fn active_meshes(&self) -> impl Iterator<Item = &TriMesh> {
        self.meshes
            .iter()
            .zip(&self.mesh_active)
            .filter(|(_, a)| **a)
            .map(|(m, _)| m)
    }

    /// Rebuilds each particle's list of candidate triangles (within radius + skin), and carries
    /// the contact history through the particle re-ordering `order` (new index -> old index;
    /// old particles missing from `order` were removed).
    ///
    /// A row's triangles serve while its sphere's centre is within skin of where the row was
    /// built: a triangle left out was at least radius + skin away, so it is still not touched.
    /// Until the next rebuild a centre x stays within skin/2 of its reference position
    /// x_ref = `refs[i]` (the neighbour list's criterion; the reference is the centre itself
    /// after a full list rebuild, and at most a quarter skin from it after a partial one), so
    /// the triangles of a sphere whose row was built within skin/2 of x_ref serve until the
    /// next rebuild too (|x − built| ≤ |x − x_ref| + |x_ref − built| < skin): they are carried
    /// over instead of queried again (the walls are fixed; after a gate opens every sphere is
    /// queried), and only their face regions are marked again from the centre (more than a
    /// skin deep: inside until the next rebuild, the centre moving less than skin/2 +
    /// |x − x_ref| ≤ 3 skin/4 from where it is).
    /// The contacts, their order and the formula each is computed by are the same either way.
    ///
    /// This is the case of every allowance at skin/2 ([`crate::engine::neighbour`]); with
    /// per-sphere allowances a ([`Self::rebuild_on`]) a fresh row reaches radius + 2a, a row
    /// built with allowance a_b is carried while |x_ref − built| < 2 a_b − a, and a face
    /// region is marked more than 2a deep: the same argument with 2a for the skin.
    pub fn rebuild(
        &mut self,
        pos: &[DVec3],
        radius: &[f64],
        refs: &[DVec3],
        skin: f64,
        order: &[u32],
        n_old: usize,
    ) {
        let allow = vec![0.5 * skin; pos.len()];
        self.rebuild_on(None, pos, radius, refs, &allow, order, n_old, || {});
    }

    /// [`Self::rebuild`] with each sphere's allowance `allow` (m; skin/2 in the plain Verlet
    /// list) and a `team`: the rows of the last particles are built on the worker,
    /// which runs `beside` after them; the same rows, so the same bits. Where the particles
    /// are split follows the clock (the side that finished first takes more particles at the
    /// next rebuild), which changes the work of each thread, not the rows. On one thread, or
    /// where a sphere's radius + skin exceeds the grid's margin (its query stamps the grid's
    /// triangles, which one thread owns), all on this thread, then `beside`.
    #[allow(clippy::too_many_arguments)]
    pub fn rebuild_on(
        &mut self,
        team: Option<&Team>,
        pos: &[DVec3],
        radius: &[f64],
        refs: &[DVec3],
        allow: &[f64],
        order: &[u32],
        n_old: usize,
        beside: impl FnOnce() + Send,
    ) {
        let old = &mut self.old;
        std::mem::swap(&mut self.cand_row, &mut old.row);
        std::mem::swap(&mut self.cand, &mut old.cand);
        std::mem::swap(&mut self.cand_in_face, &mut old.in_face);
        std::mem::swap(&mut self.cand_key, &mut old.key);
        std::mem::swap(&mut self.cand_depth, &mut old.depth);
        std::mem::swap(&mut self.built_at, &mut old.built_at);
        std::mem::swap(&mut self.built_allow, &mut old.built_allow);
        let reuse = !self.rows_stale && old.built_at.len() == n_old;
        self.rows_stale = false;
        let mut rows = Rows {
            row: &mut self.cand_row,
            cand: &mut self.cand,
            in_face: &mut self.cand_in_face,
            key: &mut self.cand_key,
            depth: &mut self.cand_depth,
            built_at: &mut self.built_at,
            built_allow: &mut self.built_allow,
        };
        rows.clear();
        rows.row.push(0);
        self.rows_carried = 0;
        match self.grid.as_mut() {
            Some(grid) => {
                let margin = grid.margin();
                let at = RowSource {
                    meshes: &self.meshes,
                    group_offset: &self.group_offset,
                    old: &self.old,
                    reuse,
                    pos,
                    radius,
                    refs,
                    order,
                    n_old,
                    allow,
                    slack: self.depth_slack,
                };
                let fits = || radius.iter().zip(allow).all(|(r, a)| r + 2.0 * a <= margin);
                match team {
                    Some(team) if fits() => {
                        let grid = &*grid;
                        let n = pos.len();
                        let mid = ((n as f64 * self.first_share) as usize).min(n);
                        let (query, query_b) = (&mut self.query, &mut self.query_b);
                        let mut second = Rows {
                            row: &mut self.rows_b.row,
                            cand: &mut self.rows_b.cand,
                            in_face: &mut self.rows_b.in_face,
                            key: &mut self.rows_b.key,
                            depth: &mut self.rows_b.depth,
                            built_at: &mut self.rows_b.built_at,
                            built_allow: &mut self.rows_b.built_allow,
                        };
                        second.clear();
                        let point = |p, _, out: &mut Vec<TriRef>| grid.query_point(p, out);
                        let (mut first_carried, mut first_secs) = (0, 0.0);
                        let (mut second_carried, mut second_secs) = (0, 0.0);
                        team.join(
                            || {
                                let t0 = Instant::now();
                                first_carried = at.fill(0..mid, &mut rows, query, point);
                                first_secs = t0.elapsed().as_secs_f64();
                            },
                            || {
                                let t0 = Instant::now();
                                second_carried = at.fill(mid..n, &mut second, query_b, point);
                                beside();
                                second_secs = t0.elapsed().as_secs_f64();
                            },
                        );
                        rows.append(&second);
                        self.rows_carried = first_carried + second_carried;
                        // the rows do not depend on where the particles are split, so the split
                        // may follow the clock: towards the side that finished first
                        let lag = (second_secs - first_secs) / (first_secs + second_secs);
                        if lag.is_finite() {
                            self.first_share = (self.first_share + 0.1 * lag).clamp(0.1, 0.9);
                        }
                    }
                    _ => {
                        // the centre's cell lists every triangle within `margin` of it
                        // (TriangleGrid's guarantee with a query radius of 0): it holds all
                        // within reach; a larger sphere queries its whole box
                        let query = |p, reach, out: &mut Vec<TriRef>| {
                            if reach <= margin {
                                grid.query_point(p, out)
                            } else {
                                grid.query(p, reach, out)
                            }
                        };
                        self.rows_carried =
                            at.fill(0..pos.len(), &mut rows, &mut self.query, query);
                        beside();
                    }
                }
            }
            None => {
                self.cand_row.resize(pos.len() + 1, 0);
                beside();
            }
        }
        self.with_cand.clear();
        let rows = self.cand_row.windows(2).enumerate();
        self.with_cand
            .extend(rows.filter(|(_, w)| w[1] > w[0]).map(|(i, _)| i as u32));
        // history: renumber the particles of the contacts of the last step
        self.new_of_old.clear();
        self.new_of_old.resize(n_old, u32::MAX);
        for (new, &old) in order.iter().enumerate() {
            self.new_of_old[old as usize] = new as u32;
        }
        self.join_contacts();
        // the slots' contacts join the general path's, to be renumbered with them
        self.contacts.extend(self.slots.contacts());
        let map = &self.new_of_old;
        self.contacts.retain_mut(|c| {
            let n = map.get(c.particle as usize).copied().unwrap_or(u32::MAX);
            c.particle = n;
            n != u32::MAX
        });
        // stable: keeps the key order within a particle
        self.contacts.sort_by_key(|c| c.particle);
        self.make_slots(radius);
    }

    /// A face slot for each sphere whose new row the pass would read as a plane (one
    /// candidate deep in its face, a usable radius), with the history of its contact of the
    /// last step, which leaves the general list; the others are the general path's. Planes
    /// are tested for every sphere, so a scene with planes keeps all in the general path.
    fn make_slots(&mut self, radius: &[f64]) {
        self.slots.clear();
        self.with_general.clear();
        for &i in &self.with_cand {
            let i = i as usize;
            let s = self.cand_row[i] as usize;
            let one = self.cand_row[i + 1] as usize == s + 1;
            let usable = radius[i].is_finite() && radius[i] > 0.0 && self.planes.is_empty();
            let active = self.mesh_active[self.cand[s].mesh as usize];
            match self.cand_in_face[s] {
                Some(plane) if one && usable && active => {
                    let (key, mesh) = (self.cand_key[s], self.cand[s].mesh);
                    self.slots.push(i as u32, plane, key, mesh);
                }
                _ => self.with_general.push(i as u32),
            }
        }
        self.slots.take_histories(&mut self.contacts);
    }

    /// How many spheres' candidate rows the last [`Self::rebuild`] carried over.
    pub fn rows_carried(&self) -> usize {
        self.rows_carried
    }

    /// Row offsets of the per-particle candidate triangle lists (for load balancing).
    pub fn candidate_rows(&self) -> &[u32] {
        &self.cand_row
    }

    /// The contacts of the current step, sorted by particle (the general path's and the face
    /// slots', merged).
    pub fn contacts(&self) -> impl Iterator<Item = WallContact<H>> + '_ {
        let mut general = self
            .contacts
            .iter()
            .chain(&self.contacts_b)
            .copied()
            .peekable();
        let mut slots = self.slots.contacts().peekable();
        std::iter::from_fn(move || match (general.peek(), slots.peek()) {
            (Some(g), Some(s)) if s.particle < g.particle => slots.next(),
            (Some(_), _) => general.next(),
            (None, _) => slots.next(),
        })
    }

    /// How many contacts the current step has.
    pub fn contact_count(&self) -> usize {
        self.contacts.len() + self.contacts_b.len() + self.slots.contact_count()
    }

    /// How many spheres have a face slot (until the next rebuild).
    pub fn face_slots(&self) -> usize {
        self.slots.len()
    }

    /// Moves the contacts of a split pass's second thread after the first's.
    fn join_contacts(&mut self) {
        self.contacts.append(&mut self.contacts_b);
        self.contacts_split = usize::MAX;
    }

    /// Starts a force pass: the contacts of the last step become the history source.
    pub fn begin_pass(&mut self) {
        std::mem::swap(&mut self.contacts, &mut self.prev);
        std::mem::swap(&mut self.contacts_b, &mut self.prev_b);
        self.contacts.clear();
        self.contacts_b.clear();
    }

    /// The whole pass on one thread (after [`Self::begin_pass`]).
    pub fn pass(&mut self) -> (WallGeom<'_>, WallPass<'_, H>) {
        let (geom, a, _) = self.split_pass(usize::MAX);
        (geom, a)
    }

    /// The pass split between two threads: particles `< at` and `>= at` (after
    /// [`Self::begin_pass`]). Each thread's contacts stay in its own list until the split
    /// changes or the list is rebuilt.
    pub fn split_pass(&mut self, at: usize) -> (WallGeom<'_>, WallPass<'_, H>, WallPass<'_, H>) {
        if at != self.contacts_split {
            // the last step was split elsewhere: re-cut its contacts (sorted by particle)
            self.prev.append(&mut self.prev_b);
            let cut = self.prev.partition_point(|c| (c.particle as usize) < at);
            self.prev_b.extend_from_slice(&self.prev[cut..]);
            self.prev.truncate(cut);
            self.contacts_split = at;
        }
        let (prev_a, prev_b) = (&self.prev[..], &self.prev_b[..]);
        let geom = WallGeom {
            meshes: &self.meshes,
            mesh_active: &self.mesh_active,
            group_offset: &self.group_offset,
            has_grid: self.grid.is_some(),
            planes: &self.planes,
            cand_row: &self.cand_row,
            cand: &self.cand,
            cand_in_face: &self.cand_in_face,
            cand_key: &self.cand_key,
            with_cand: &self.with_cand,
            with_general: &self.with_general,
        };
        let (slots_a, slots_b) = self.slots.split(at);
        let a = WallPass {
            prev: prev_a,
            cursor: 0,
            out: &mut self.contacts,
            hits: &mut self.hits,
            slots: slots_a,
        };
        let b = WallPass {
            prev: prev_b,
            cursor: 0,
            out: &mut self.contacts_b,
            hits: &mut self.hits_b,
            slots: slots_b,
        };
        (geom, a, b)
    }
}

/// What a force pass over the walls reads, shared by the threads.
pub struct WallGeom<'a> {
    meshes: &'a [TriMesh],
    mesh_active: &'a [bool],
    group_offset: &'a [u32],
    has_grid: bool,
    planes: &'a [Plane],
    cand_row: &'a [u32],
    cand: &'a [TriRef],
    cand_in_face: &'a [Option<FacePlane>],
    cand_key: &'a [u32],
    with_cand: &'a [u32],
    with_general: &'a [u32],
}

impl WallGeom<'_> {
    /// The particles of `lo..hi` that can touch a wall until the next rebuild, in increasing
    /// order, when that is not all of them: those with a candidate triangle, if no plane is
    /// active. `None` when a plane is active (every particle is tested against it).
    pub fn reachable(&self, lo: usize, hi: usize) -> Option<&[u32]> {
        self.unless_a_plane(self.with_cand, lo, hi)
    }

    /// [`Self::reachable`] without the spheres of the face slots, whose contacts
    /// [`WallPass::slots`] gives: the spheres [`WallPass::for_each_contact`] is for.
    pub fn general(&self, lo: usize, hi: usize) -> Option<&[u32]> {
        self.unless_a_plane(self.with_general, lo, hi)
    }

    /// The entries of the increasing list `w` in `lo..hi`; `None` when a plane is active.
    fn unless_a_plane<'w>(&self, w: &'w [u32], lo: usize, hi: usize) -> Option<&'w [u32]> {
        if self.planes.iter().any(|p| p.active) {
            return None;
        }
        let a = w.partition_point(|&i| (i as usize) < lo);
        let b = w.partition_point(|&i| (i as usize) < hi);
        Some(&w[a..b])
    }
}

/// One thread's share of a force pass: its particles in increasing order, the contacts of the
/// last step from its first particle on (`prev`), and where its contacts go (`out`).
pub struct WallPass<'a, H> {
    prev: &'a [WallContact<H>],
    cursor: usize,
    out: &'a mut Vec<WallContact<H>>,
    hits: &'a mut Vec<WallHit>,
    /// the face slots of this share's spheres
    pub slots: SlotsPart<'a, H>,
}

impl<H: Copy + Default> WallPass<'_, H> {
    /// Contacts this pass has found so far.
    pub fn contacts_len(&self) -> usize {
        self.out.len()
    }

    /// The contacts found from the `first`-th on (their histories may be updated in place).
    pub fn contacts_since(&mut self, first: usize) -> &mut [WallContact<H>] {
        &mut self.out[first..]
    }

    /// Contacts of particle `i` (called for i in increasing order within a pass), with the
    /// history each had at the last step. `f` evaluates the law and may update the history.
    #[inline]
    pub fn for_each_contact(
        &mut self,
        g: &WallGeom<'_>,
        i: usize,
        center: DVec3,
        radius: f64,
        mut f: impl FnMut(&WallTouch, &mut H),
    ) {
        let i32_ = i as u32;
        while self.cursor < self.prev.len() && self.prev[self.cursor].particle < i32_ {
            self.cursor += 1;
        }
        let prev_start = self.cursor;
        let mut prev_end = prev_start;
        while prev_end < self.prev.len() && self.prev[prev_end].particle == i32_ {
            prev_end += 1;
        }
        let mut touches =
            |t: WallTouch, contacts: &mut Vec<WallContact<H>>, prev: &[WallContact<H>]| {
                let mut hist = prev
                    .iter()
                    .find(|c| c.key == t.key)
                    .map(|c| c.hist)
                    .unwrap_or_default();
                f(&t, &mut hist);
                contacts.push(WallContact {
                    particle: i32_,
                    key: t.key,
                    overlap: t.overlap,
                    hist,
                });
            };
        let prev = &self.prev[prev_start..prev_end];
        if g.has_grid {
            let (s, e) = (g.cand_row[i] as usize, g.cand_row[i + 1] as usize);
            // most spheres near a wall have one candidate, deep in a flat face: its contact is
            // the plane's (the narrow phase would find the same one Face hit, and no other to
            // sort or merge), read without the general test's lookups
            let single_face = if e == s + 1 { g.cand_in_face[s] } else { None };
            if let Some(plane) = single_face {
                let usable = radius.is_finite() && radius > 0.0 && center.is_finite();
                if usable && g.mesh_active[g.cand[s].mesh as usize] {
                    if let Some((normal, overlap)) = plane.contact(center, radius) {
                        let key = g.cand_key[s];
                        touches(
                            WallTouch {
                                key,
                                normal,
                                overlap,
                            },
                            self.out,
                            prev,
                        );
                    }
                }
            } else if s < e {
                let (cand, in_face) = (&g.cand[s..e], &g.cand_in_face[s..e]);
                sphere_mesh_contacts_in_faces(center, radius, g.meshes, cand, in_face, self.hits);
                for h in self.hits.iter() {
                    if !g.mesh_active[h.mesh as usize] {
                        continue;
                    }
                    let t = WallTouch {
                        key: g.group_offset[h.mesh as usize] + h.group,
                        normal: h.normal,
                        overlap: h.overlap,
                    };
                    touches(t, self.out, prev);
                }
            }
        }
        for (k, pl) in g.planes.iter().enumerate() {
            if !pl.active {
                continue;
            }
            let d = (center - pl.point).dot(pl.normal);
            if d < radius && d > -radius {
                let t = WallTouch {
                    key: PLANE_KEY | k as u32,
                    normal: pl.normal,
                    overlap: radius - d,
                };
                touches(t, self.out, prev);
            }
        }
        self.cursor = prev_end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::contact::sphere_mesh_contacts;
    use crate::geometry::tri_grid::TriRef;
    use crate::geometry::vfunnel::VFunnel;
    use rand::{Rng, SeedableRng};

    #[test]
    fn an_active_plane_makes_every_particle_reachable() {
        let plane = Plane {
            point: DVec3::ZERO,
            normal: DVec3::Z,
            gate: true,
            active: true,
        };
        let mut walls = WallSet::<()>::new(Vec::new(), Vec::new(), vec![plane], 1.0, 0.1).unwrap();
        let pos = [DVec3::Z, DVec3::Z * 5.0];
        walls.rebuild(&pos, &[0.5; 2], &pos, 0.1, &[0, 1], 2);
        walls.begin_pass();
        assert_eq!(walls.pass().0.reachable(0, 2), None);
        // the gate plane removed: no plane, no mesh, nothing to touch
        assert!(walls.open_gate());
        walls.begin_pass();
        assert_eq!(walls.pass().0.reachable(0, 2), Some(&[][..]));
    }

    /// A sphere resting on the middle of a one-triangle gate (one candidate, deep in its face:
    /// the pass's plane path) touches it with the plane's overlap and normal, and no longer once
    /// the gate is open, even before the candidate lists are rebuilt.
    #[test]
    fn an_open_gate_is_not_touched_on_the_plane_path() {
        let v = |x: f64, y: f64| DVec3::new(x, y, 0.0);
        let gate =
            TriMesh::from_triangles("gate", &[[v(-1.0, -1.0), v(2.0, -1.0), v(-1.0, 2.0)]], 0.0)
                .unwrap();
        let mut walls = WallSet::<()>::new(vec![gate], vec![true], Vec::new(), 0.5, 0.2).unwrap();
        let (r, skin) = (0.1, 0.02);
        let centre = DVec3::new(0.0, 0.0, 0.09);
        walls.rebuild(&[centre], &[r], &[centre], skin, &[0], 1);
        let touches = |walls: &mut WallSet<()>| {
            walls.begin_pass();
            let (geom, mut pass) = walls.pass();
            assert_eq!(geom.cand_row, &[0, 1]);
            assert!(geom.cand_in_face[0].is_some());
            let mut got = Vec::new();
            pass.for_each_contact(&geom, 0, centre, r, |t, _| got.push((t.normal, t.overlap)));
            got
        };
        let got = touches(&mut walls);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].0, DVec3::Z);
        assert!((got[0].1 - 0.01).abs() < 1e-15, "overlap {}", got[0].1);
        assert!(walls.open_gate());
        assert_eq!(touches(&mut walls), Vec::new());
    }

    /// Sphere radius and skin of the funnel tests (m).
    const R: f64 = 0.0025;
    const SKIN: f64 = 0.000625;

    /// `n` centres near the walls of `f`: inside the funnel's box, within 1.5 R of the funnel.
    fn near_the_walls(f: &VFunnel, n: usize, rng: &mut impl Rng) -> Vec<DVec3> {
        let mut pos = Vec::new();
        while pos.len() < n {
            let p = DVec3::new(
                rng.gen_range(-0.14..0.14),
                rng.gen_range(-0.001..0.031),
                rng.gen_range(-0.003..0.28),
            );
            if f.contains(p, -1.5 * R) && !f.contains(p, 1.5 * R) {
                pos.push(p);
            }
        }
        pos
    }

    /// The funnel's walls and gate (the gate second) for spheres of radius R with skin SKIN.
    fn funnel_walls(meshes: &[TriMesh]) -> WallSet<()> {
        WallSet::<()>::new(
            meshes.to_vec(),
            vec![false, true],
            Vec::new(),
            2.0 * R + SKIN,
            R + SKIN,
        )
        .unwrap()
    }

    /// `p` moved by `dist` straight towards the nearest point of `meshes` (m).
    fn towards_the_walls(p: DVec3, dist: f64, meshes: &[TriMesh]) -> DVec3 {
        let q = meshes
            .iter()
            .flat_map(|m| (0..m.triangles.len()).map(move |t| m.triangle(t)))
            .map(|[a, b, c]| closest_point_on_triangle(p, a, b, c).0)
            .min_by(|x, y| p.distance(*x).total_cmp(&p.distance(*y)))
            .unwrap();
        p + (q - p).normalize() * dist
    }

    /// `pos` moved: the even spheres by just under skin/2 straight towards the nearest wall
    /// point (the worst case), the odd ones in a random direction by `odd(u)`, u uniform in
    /// [0, 1).
    fn step_apart(
        pos: &[DVec3],
        meshes: &[TriMesh],
        rng: &mut impl Rng,
        odd: impl Fn(f64) -> f64,
    ) -> Vec<DVec3> {
        pos.iter()
            .enumerate()
            .map(|(i, p)| match i % 2 {
                0 => towards_the_walls(*p, 0.499 * SKIN, meshes),
                _ => {
                    let d = DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
                    *p + d.normalize() * odd(rng.gen())
                }
            })
            .collect()
    }

    /// The contacts from the rows of `walls` of spheres at `later` are those (more than 500)
    /// from rows built afresh at `now`, bit for bit.
    fn assert_fresh_contacts(
        walls: &mut WallSet<()>,
        meshes: &[TriMesh],
        now: &[DVec3],
        later: &[DVec3],
    ) {
        let n = now.len();
        let identity: Vec<u32> = (0..n as u32).collect();
        let mut fresh = funnel_walls(meshes);
        fresh.rebuild(now, &vec![R; n], now, SKIN, &identity, n);
        let (a, b) = (contacts_at(walls, later), contacts_at(&mut fresh, later));
        assert!(a.len() > 500, "only {} contacts", a.len());
        assert_eq!(a, b);
    }

    /// The wall contacts of spheres of radius R at `at` from the rows of `w`: sphere, face
    /// group key, and the overlap's and the normal's bits.
    fn contacts_at(w: &mut WallSet<()>, at: &[DVec3]) -> Vec<(usize, u32, u64, [u64; 3])> {
        w.begin_pass();
        let (geom, mut pass) = w.pass();
        let mut got = Vec::new();
        for (i, p) in at.iter().enumerate() {
            pass.for_each_contact(&geom, i, *p, R, |t, _| {
                got.push((
                    i,
                    t.key,
                    t.overlap.to_bits(),
                    t.normal.to_array().map(f64::to_bits),
                ))
            });
        }
        got
    }

    /// Everything a rebuild leaves for the passes: rows, candidates with their face planes,
    /// keys, depths (bits), where the rows were built, and the count carried over.
    #[allow(clippy::type_complexity)]
    fn rows_of(
        w: &WallSet<()>,
    ) -> (
        Vec<u32>,
        Vec<TriRef>,
        Vec<Option<FacePlane>>,
        Vec<u32>,
        Vec<u64>,
        Vec<DVec3>,
        usize,
    ) {
        (
            w.cand_row.clone(),
            w.cand.clone(),
            w.cand_in_face.clone(),
            w.cand_key.clone(),
            w.cand_depth.iter().map(|d| d.to_bits()).collect(),
            w.built_at.clone(),
            w.rows_carried,
        )
    }

    /// On two threads a rebuild gives the rows of one thread wherever the particles are split
    /// between the two, fresh and carried rows alike, and runs the work beside it once.
    #[test]
    fn a_rebuild_on_two_threads_gives_the_rows_of_one() {
        let f = VFunnel::default();
        let meshes = vec![f.walls_mesh().unwrap(), f.gate_mesh().unwrap()];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let pos = near_the_walls(&f, 1500, &mut rng);
        let n = pos.len();
        let identity: Vec<u32> = (0..n as u32).collect();
        // the second rebuild carries the even spheres' rows, through a re-ordering that drops
        // a particle
        let moved = step_apart(&pos, &meshes, &mut rng, |_| 0.6 * SKIN);
        let order: Vec<u32> = (0..n as u32 - 1).rev().collect();
        let now: Vec<DVec3> = order.iter().map(|&o| moved[o as usize]).collect();
        let (r0, r1) = (vec![R; n], vec![R; now.len()]);
        let (a0, a1) = (vec![0.5 * SKIN; n], vec![0.5 * SKIN; now.len()]);
        let mut one = funnel_walls(&meshes);
        one.rebuild(&pos, &r0, &pos, SKIN, &identity, n);
        let first = rows_of(&one);
        one.rebuild(&now, &r1, &now, SKIN, &order, n);
        let second = rows_of(&one);
        assert!(second.6 > 0 && second.6 < now.len(), "some rows carried");
        let team = Team::new().unwrap();
        for share in [0.1, 0.5, 0.9, 1.0] {
            let mut two = funnel_walls(&meshes);
            let mut runs = 0;
            two.first_share = share;
            two.rebuild_on(Some(&team), &pos, &r0, &pos, &a0, &identity, n, || {
                runs += 1
            });
            assert_eq!(rows_of(&two), first, "share {share}, fresh rows");
            two.first_share = share;
            two.rebuild_on(Some(&team), &now, &r1, &now, &a1, &order, n, || runs += 1);
            assert_eq!(rows_of(&two), second, "share {share}, carried rows");
            assert_eq!(runs, 2);
        }
    }

    /// The wall contacts of spheres at `at` from the rows of `w`: sphere and face group key,
    /// with the overlap (the formula, plane or closest point, may differ by round-off).
    fn contact_keys(w: &mut WallSet<()>, at: &[DVec3]) -> Vec<(usize, u32, f64)> {
        w.begin_pass();
        let (geom, mut pass) = w.pass();
        let mut got = Vec::new();
        for (i, p) in at.iter().enumerate() {
            pass.for_each_contact(&geom, i, *p, R, |t, _| got.push((i, t.key, t.overlap)));
        }
        got
    }

    /// With per-sphere allowances (skin/2 to twice that), rows built fresh or carried over find
    /// every wall contact of spheres that moved up to their allowance from their references,
    /// straight towards the walls (the worst case).
    #[test]
    fn rows_with_allowances_find_every_contact_within_them() {
        let f = VFunnel::default();
        let meshes = vec![f.walls_mesh().unwrap(), f.gate_mesh().unwrap()];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(29);
        let pos = near_the_walls(&f, 2000, &mut rng);
        let n = pos.len();
        let identity: Vec<u32> = (0..n as u32).collect();
        let radius = vec![R; n];
        let allow = |rng: &mut rand_chacha::ChaCha8Rng| match rng.gen_range(0..3) {
            0 => 0.5 * SKIN,
            1 => SKIN,
            _ => (0.5 + 0.5 * rng.gen::<f64>()) * SKIN,
        };
        let a0: Vec<f64> = (0..n).map(|_| allow(&mut rng)).collect();
        let mut walls = funnel_walls(&meshes);
        walls.rebuild_on(None, &pos, &radius, &pos, &a0, &identity, n, || {});
        let check = |walls: &mut WallSet<()>, refs: &[DVec3], a: &[f64], what: &str| {
            let later: Vec<DVec3> = refs
                .iter()
                .zip(a)
                .map(|(r, a)| towards_the_walls(*r, 0.999 * a, &meshes))
                .collect();
            let mut fresh = funnel_walls(&meshes);
            fresh.rebuild(&later, &radius, &later, SKIN, &identity, n);
            let (got, want) = (
                contact_keys(walls, &later),
                contact_keys(&mut fresh, &later),
            );
            assert!(want.len() > 500, "{what}: only {} contacts", want.len());
            assert_eq!(got.len(), want.len(), "{what}: every contact found");
            for (g, w) in got.iter().zip(&want) {
                assert_eq!((g.0, g.1), (w.0, w.1), "{what}");
                assert!(
                    (g.2 - w.2).abs() < 1e-12,
                    "{what}: overlap {} against {}",
                    g.2,
                    w.2
                );
            }
        };
        check(&mut walls, &pos, &a0, "fresh rows");
        // the next rebuild: the references moved by up to 0.45 of the allowance they had (the
        // rows' build), the allowances drawn again (some carried rows then serve, some not),
        // the centres up to half the new allowance from the references
        let refs: Vec<DVec3> = pos
            .iter()
            .zip(&a0)
            .map(|(p, a)| towards_the_walls(*p, 0.45 * a * rng.gen::<f64>(), &meshes))
            .collect();
        let a1: Vec<f64> = (0..n).map(|_| allow(&mut rng)).collect();
        let now: Vec<DVec3> = refs
            .iter()
            .zip(&a1)
            .map(|(r, a)| towards_the_walls(*r, 0.499 * a, &meshes))
            .collect();
        walls.rebuild_on(None, &now, &radius, &refs, &a1, &identity, n, || {});
        let carried = walls.rows_carried();
        assert!(carried > 100 && carried < n - 100, "{carried} carried");
        check(&mut walls, &refs, &a1, "carried and fresh rows");
    }

    /// A row carried over at a rebuild (its sphere moved less than skin/2 since the row was
    /// built) gives, until the next rebuild, the contacts of a row queried afresh, bit for
    /// bit, through a re-ordering that drops a particle; a row whose sphere moved more is
    /// queried again, and after a gate opens every row is.
    #[test]
    fn carried_rows_give_the_contacts_of_fresh_rows() {
        let f = VFunnel::default();
        let meshes = vec![f.walls_mesh().unwrap(), f.gate_mesh().unwrap()];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let pos = near_the_walls(&f, 2000, &mut rng);
        let n = pos.len();
        let mut walls = funnel_walls(&meshes);
        let identity: Vec<u32> = (0..n as u32).collect();
        walls.rebuild(&pos, &vec![R; n], &pos, SKIN, &identity, n);
        assert_eq!(
            walls.rows_carried(),
            0,
            "the first build queries every sphere"
        );
        // the even spheres move by just under skin/2 towards the walls, the odd ones by more
        // (in a random direction); then the particles are re-ordered (reversed) and the last
        // one is dropped
        let moved = step_apart(&pos, &meshes, &mut rng, |_| 0.6 * SKIN);
        let order: Vec<u32> = (0..n as u32 - 1).rev().collect();
        let now: Vec<DVec3> = order.iter().map(|&o| moved[o as usize]).collect();
        let radius = vec![R; now.len()];
        walls.rebuild(&now, &radius, &now, SKIN, &order, n);
        let carried = order.iter().filter(|&&o| o % 2 == 0).count();
        assert_eq!(walls.rows_carried(), carried);
        // until the next rebuild each sphere moves up to skin/2 more, towards the walls
        let later: Vec<DVec3> = now
            .iter()
            .map(|p| towards_the_walls(*p, 0.499 * SKIN, &meshes))
            .collect();
        assert_fresh_contacts(&mut walls, &meshes, &now, &later);
        // the gate opened: nothing is carried at the next rebuild
        assert!(walls.open_gate());
        walls.rebuild(
            &later,
            &radius,
            &later,
            SKIN,
            &identity[..later.len()],
            later.len(),
        );
        assert_eq!(walls.rows_carried(), 0);
    }

    /// The funnel's meshes, spheres of radius R near them (about 2000 tries from `seed`) and
    /// their walls with rows built, with the random generator to move the spheres on.
    fn built_near_the_walls(
        seed: u64,
    ) -> (
        Vec<TriMesh>,
        rand_chacha::ChaCha8Rng,
        Vec<DVec3>,
        WallSet<()>,
    ) {
        let f = VFunnel::default();
        let meshes = vec![f.walls_mesh().unwrap(), f.gate_mesh().unwrap()];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let pos = near_the_walls(&f, 2000, &mut rng);
        let n = pos.len();
        let identity: Vec<u32> = (0..n as u32).collect();
        let mut walls = funnel_walls(&meshes);
        walls.rebuild(&pos, &vec![R; n], &pos, SKIN, &identity, n);
        (meshes, rng, pos, walls)
    }

    /// One force pass's wall contacts of spheres at `pos` on `w`, each history counting the
    /// steps in a row its contact has lasted: the face slots' and the general path's, as the
    /// force pass takes them. As (sphere, key, overlap bits, history), in sphere order.
    fn counted_pass(w: &mut WallSet<u32>, pos: &[DVec3]) -> Vec<(u32, u32, u64, u32)> {
        w.begin_pass();
        let (geom, mut pass) = w.pass();
        let radius = vec![R; pos.len()];
        let count = |h: &mut u32| *h += 1;
        pass.slots
            .for_each_touching(pos, &radius, |_, _, _, h| count(h));
        for &i in geom.general(0, pos.len()).unwrap() {
            let i = i as usize;
            pass.for_each_contact(&geom, i, pos[i], R, |_, h| count(h));
        }
        let c = w
            .contacts()
            .map(|c| (c.particle, c.key, c.overlap.to_bits(), c.hist));
        c.collect()
    }

    /// The face slots (spheres whose row is one candidate deep in its face) give the contacts
    /// and histories the general path gives them, step by step, through rebuilds that
    /// re-order the spheres, drop one, and move spheres between the slots and the general
    /// path. The general path alone is what a scene with a plane takes (here one inactive).
    #[test]
    fn face_slots_give_the_general_paths_contacts_and_histories() {
        let f = VFunnel::default();
        let meshes = vec![f.walls_mesh().unwrap(), f.gate_mesh().unwrap()];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut pos = near_the_walls(&f, 2000, &mut rng);
        let mut vel: Vec<DVec3> = (0..pos.len())
            .map(|_| (DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5).normalize() * 0.05 * SKIN)
            .collect();
        let far = Plane {
            point: DVec3::splat(10.0),
            normal: DVec3::Z,
            gate: false,
            active: false,
        };
        let make = |planes: Vec<Plane>| {
            WallSet::<u32>::new(
                meshes.clone(),
                vec![false, true],
                planes,
                2.0 * R + SKIN,
                R + SKIN,
            )
            .unwrap()
        };
        let (mut slotted, mut general) = (make(Vec::new()), make(vec![far]));
        let (mut carried, mut slots, mut contacts) = (0, 0, 0);
        for step in 0..40 {
            if step % 5 == 0 {
                // re-ordered (reversed), and one sphere dropped at the second rebuild
                let n_old = pos.len();
                let keep = n_old - usize::from(step == 5);
                let order: Vec<u32> = (0..keep as u32).rev().collect();
                pos = order.iter().map(|&o| pos[o as usize]).collect();
                vel = order.iter().map(|&o| vel[o as usize]).collect();
                let radius = vec![R; pos.len()];
                for w in [&mut slotted, &mut general] {
                    w.rebuild(&pos, &radius, &pos, SKIN, &order, n_old);
                }
                assert_eq!(general.face_slots(), 0);
                slots += slotted.face_slots();
            }
            let (a, b) = (
                counted_pass(&mut slotted, &pos),
                counted_pass(&mut general, &pos),
            );
            if a != b {
                let at = a.iter().zip(&b).position(|(x, y)| x != y);
                let (na, nb) = (a.len(), b.len());
                panic!("step {step}: {na} and {nb} contacts, the first difference at {at:?}");
            }
            contacts += a.len();
            carried += a.iter().filter(|c| c.3 > 5).count();
            for (p, v) in pos.iter_mut().zip(&vel) {
                *p += *v;
            }
        }
        assert!(
            slots > 8 * 500 && contacts > 40 * 500,
            "{slots} slots, {contacts} contacts"
        );
        assert!(carried > 1000, "{carried} contacts older than a rebuild");
    }

    /// A carried row's face regions, read from the depth stored when the row was built where
    /// the motion since settles them, are those the face test gives at the centre now, for
    /// every candidate; the spheres moved by up to 0.74 skin, so that many depths lie within
    /// that motion of the skin and take the test itself.
    #[test]
    fn carried_face_regions_are_the_face_test_at_the_centre_now() {
        let (meshes, mut rng, pos, mut walls) = built_near_the_walls(13);
        let n = pos.len();
        let (radius, identity) = (vec![R; n], (0..n as u32).collect::<Vec<u32>>());
        // references within skin/2 of the rows' build (all carried), centres a further quarter
        // skin off in a random direction
        let refs = step_apart(&pos, &meshes, &mut rng, |u| 0.499 * SKIN * u);
        let now = step_apart(&refs, &meshes, &mut rng, |u| 0.249 * SKIN * u);
        walls.rebuild(&now, &radius, &refs, SKIN, &identity, n);
        assert_eq!(walls.rows_carried(), n);
        let (mut deep, mut near) = (0, 0);
        for (i, p) in now.iter().enumerate() {
            let (s, e) = (walls.cand_row[i] as usize, walls.cand_row[i + 1] as usize);
            let moved = p.distance(walls.built_at[i]);
            for k in s..e {
                let t = walls.cand[k];
                let m = &meshes[t.mesh as usize];
                let tri = t.tri as usize;
                let (want, _) = deep_face(m, tri, m.triangle(tri), *p, SKIN);
                assert_eq!(walls.cand_in_face[k], want, "sphere {i}, candidate {k}");
                deep += usize::from(want.is_some());
                // a depth that the stored one and the motion do not settle
                near += usize::from((walls.cand_depth[k] - SKIN).abs() <= moved);
            }
        }
        assert!(deep > 500 && near > 50, "{deep} deep, {near} near the skin");
    }

    /// After a partial list rebuild a sphere's reference may be a quarter skin from its
    /// centre: a row built within skin/2 of the reference is carried although the centre is
    /// farther from where the row was built, and gives the contacts of a fresh row until the
    /// next rebuild (the centre within skin/2 of its reference).
    #[test]
    fn rows_carried_by_the_reference_give_the_contacts_of_fresh_rows() {
        let (meshes, mut rng, pos, mut walls) = built_near_the_walls(12);
        let n = pos.len();
        let (radius, identity) = (vec![R; n], (0..n as u32).collect::<Vec<u32>>());
        // references: the even spheres' just under skin/2 towards the walls from where their
        // rows were built, the odd ones' 0.6 skin away; the centres a further quarter skin
        // towards the walls (0.74 skin from the even rows' build)
        let refs = step_apart(&pos, &meshes, &mut rng, |_| 0.6 * SKIN);
        let now: Vec<DVec3> = refs
            .iter()
            .map(|r| towards_the_walls(*r, 0.249 * SKIN, &meshes))
            .collect();
        walls.rebuild(&now, &radius, &refs, SKIN, &identity, n);
        assert_eq!(walls.rows_carried(), n / 2);
        let later: Vec<DVec3> = refs
            .iter()
            .map(|r| towards_the_walls(*r, 0.499 * SKIN, &meshes))
            .collect();
        assert_fresh_contacts(&mut walls, &meshes, &now, &later);
    }

    fn walls_rows_with_candidates(g: &WallGeom<'_>) -> Vec<u32> {
        let n = g.cand_row.len() - 1;
        (0..n as u32)
            .filter(|&i| g.cand_row[i as usize + 1] > g.cand_row[i as usize])
            .collect()
    }

    /// The candidate triangles kept at a rebuild (those within radius + skin) give the same
    /// contacts, in the same order, as every triangle of the walls, for spheres moved by up to
    /// skin/2 since the rebuild (the neighbour list's rebuild rule).
    #[test]
    fn kept_candidates_find_every_contact_until_the_next_rebuild() {
        let f = VFunnel::default();
        let meshes = vec![f.walls_mesh().unwrap(), f.gate_mesh().unwrap()];
        let all: Vec<TriRef> = meshes
            .iter()
            .enumerate()
            .flat_map(|(m, mesh)| {
                (0..mesh.triangles.len() as u32).map(move |tri| TriRef {
                    mesh: m as u32,
                    tri,
                })
            })
            .collect();
        let (r, skin) = (R, SKIN);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let pos = near_the_walls(&f, 3000, &mut rng);
        let radius = vec![r; pos.len()];
        let mut walls = funnel_walls(&meshes);
        let order: Vec<u32> = (0..pos.len() as u32).collect();
        walls.rebuild(&pos, &radius, &pos, skin, &order, pos.len());
        // the filter drops some of the triangles the grid's cells hold (here, with every
        // centre near a wall, about a third)
        let mut grid = TriangleGrid::new(&meshes, 2.0 * r + skin, 0.0).unwrap();
        let mut q = Vec::new();
        let unfiltered: usize = pos
            .iter()
            .map(|p| {
                grid.query(*p, r + skin, &mut q);
                q.len()
            })
            .sum();
        assert!(
            (walls.candidate_rows()[pos.len()] as usize) < unfiltered,
            "kept {} of {unfiltered}",
            walls.candidate_rows()[pos.len()]
        );
        // half of the spheres move by almost skin/2 straight towards the nearest wall point
        // (the worst case), the others by a random step
        let moved = step_apart(&pos, &meshes, &mut rng, |u| 0.499 * skin * u);
        walls.begin_pass();
        let (geom, mut pass) = walls.pass();
        // the particles that can touch: exactly those with candidates, any sub-range
        let rows = walls_rows_with_candidates(&geom);
        assert!(!rows.is_empty() && rows.len() < moved.len());
        assert_eq!(geom.reachable(0, moved.len()), Some(&rows[..]));
        let (lo, hi) = (moved.len() / 3, 2 * moved.len() / 3);
        let part: Vec<u32> = rows
            .iter()
            .copied()
            .filter(|&i| (lo..hi).contains(&(i as usize)))
            .collect();
        assert_eq!(geom.reachable(lo, hi), Some(&part[..]));
        // most kept candidates are deep in a face: their contacts are plane contacts
        let in_face = geom.cand_in_face.iter().filter(|f| f.is_some()).count();
        assert!(
            2 * in_face > geom.cand.len() && in_face < geom.cand.len(),
            "{in_face} of {} candidates in a face",
            geom.cand.len()
        );
        // both paths of the pass are taken: rows of one candidate deep in a face (the plane
        // read directly) and the rest (the general narrow phase)
        let single_face = (0..moved.len())
            .filter(|&i| {
                let (s, e) = (geom.cand_row[i] as usize, geom.cand_row[i + 1] as usize);
                e == s + 1 && geom.cand_in_face[s].is_some()
            })
            .count();
        assert!(
            2 * single_face > rows.len() && single_face < rows.len(),
            "{single_face} of {} rows are one candidate in a face",
            rows.len()
        );
        let mut hits = Vec::new();
        let mut contacts = 0;
        for (i, p) in moved.iter().enumerate() {
            let mut got = Vec::new();
            pass.for_each_contact(&geom, i, *p, r, |t, _| {
                got.push((t.key, t.overlap, t.normal))
            });
            sphere_mesh_contacts(*p, r, &meshes, &all, &mut hits);
            let keys = |v: &[(u32, f64, DVec3)]| v.iter().map(|c| c.0).collect::<Vec<_>>();
            let want: Vec<(u32, f64, DVec3)> = hits
                .iter()
                .map(|h| {
                    (
                        geom.group_offset[h.mesh as usize] + h.group,
                        h.overlap,
                        h.normal,
                    )
                })
                .collect();
            assert_eq!(keys(&got), keys(&want), "sphere {i} at {p}");
            // a plane contact's overlap and normal differ from the closest point's by round-off
            for (g, w) in got.iter().zip(&want) {
                assert!((g.1 - w.1).abs() <= 1e-12 * r, "sphere {i}: {g:?} {w:?}");
                assert!((g.2 - w.2).length() <= 1e-9, "sphere {i}: {g:?} {w:?}");
            }
            contacts += got.len();
        }
        assert!(contacts > 1000, "only {contacts} contacts tested");
    }
}
