//! Sphere-mesh narrow phase with de-duplication of contacts across triangles.
//!
//! **Rule (local-minimum criterion).** A wall contact is a local minimum of the distance from
//! the sphere centre `c` to the wall surface. For a triangle the distance to `c` is a convex
//! function, so the closest point `q_T` is its only local minimum on `T`. Hence:
//! * a `Face` hit (q strictly inside T) is always a local minimum of the surface: accepted;
//! * an `Edge`/`Vertex` hit q of triangle B is a local minimum of the surface iff every other
//!   triangle T of the same mesh that shares that edge (both vertices) / that vertex has its
//!   own closest point at q too (|q_T - q| <= tol); if some neighbour has a different closest
//!   point, the distance decreases into that neighbour and q is not a contact;
//! * finally, hits whose closest points coincide (|q1 - q2| <= tol, tol = `POINT_TOL_REL *
//!   radius`) are one contact: the first in the order (Face, Edge, Vertex), then (mesh, tri)
//!   is kept. This also merges coincident hits across meshes (which share no topology) and
//!   round-off ties (a point on a diagonal classified `Face` by both triangles).
//!
//! Consequences: flat surface of many triangles -> 1 contact (also exactly over an edge or a
//! vertex); convex edge / vertex -> 1 contact; concave corner -> one contact per face touched.
//! This refines the usual "skip edge/vertex contacts whose neighbour already has a contact"
//! rule: it is order independent and does not keep spurious edge contacts of a neighbour that
//! only shares a vertex. Walls are two-sided (a sphere on either side is in contact).

use glam::DVec3;

use crate::geometry::closest::{closest_point_on_triangle, Feature};
use crate::geometry::mesh::TriMesh;
use crate::geometry::tri_grid::TriRef;

/// Closest points closer than `POINT_TOL_REL * radius` (m) are the same contact point.
pub const POINT_TOL_REL: f64 = 1e-6;

/// One sphere-wall contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallHit {
    pub mesh: u32,
    pub tri: u32,
    /// Face group of `tri` (key for tangential history).
    pub group: u32,
    /// Closest point on the wall, m.
    pub point: DVec3,
    /// Unit vector from `point` towards the sphere centre (direction of the wall's push on
    /// the sphere). If the centre lies on the wall (distance < 1e-12 radius), the triangle
    /// normal is used.
    pub normal: DVec3,
    /// radius - distance(centre, point) > 0, m.
    pub overlap: f64,
    pub feature: Feature,
}

#[inline]
fn rank(f: Feature) -> u8 {
    match f {
        Feature::Face => 0,
        Feature::Edge(_) => 1,
        Feature::Vertex(_) => 2,
    }
}

#[inline]
fn closest_on(m: &TriMesh, t: u32, p: DVec3) -> DVec3 {
    let [a, b, c] = m.triangle(t as usize);
    closest_point_on_triangle(p, a, b, c).0
}

/// Contacts of the sphere (`center`, `radius` in m) with the candidate triangles (e.g. from
/// `TriangleGrid::query`), de-duplicated by the rule in the module doc. `out` is cleared and
/// filled; no other allocation. A contact needs distance < radius (strict). Candidates with
/// out-of-range indices are ignored; duplicate candidates are harmless.
pub fn sphere_mesh_contacts(
    center: DVec3,
    radius: f64,
    meshes: &[TriMesh],
    candidates: &[TriRef],
    out: &mut Vec<WallHit>,
) {
    sphere_mesh_contacts_in_faces(center, radius, meshes, candidates, &[], out);
}

/// In-plane distance (m) from the projection of `p` onto the plane of triangle (a, b, c) to
/// the nearest of its three edge lines: positive when the projection lies inside the triangle,
/// negative outside. `n` is the unit normal (b - a) x (c - a) / |...| (`TriMesh::normals`).
/// Edge (s, t): ((t - s) x (p - s)) . n / |t - s|.
pub fn face_depth(p: DVec3, a: DVec3, b: DVec3, c: DVec3, n: DVec3) -> f64 {
    let edge = |s: DVec3, t: DVec3| (t - s).cross(p - s).dot(n) / (t - s).length();
    edge(a, b).min(edge(b, c)).min(edge(c, a))
}

/// The plane of a triangle whose face region holds a sphere centre's projection: unit normal
/// n (`TriMesh::normals`) and offset n . a (m), for [`sphere_mesh_contacts_in_faces`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FacePlane {
    pub normal: DVec3,
    pub offset: f64,
}

impl FacePlane {
    pub fn of(m: &TriMesh, t: usize) -> Self {
        let n = m.normals[t];
        FacePlane {
            normal: n,
            offset: n.dot(m.vertices[m.triangles[t][0] as usize]),
        }
    }

    /// The contact of a sphere whose centre projects inside the face: with the signed distance
    /// s = n . c - offset (m), `Some((normal, overlap))` if |s| < radius (strict), the normal
    /// sign(s) n from the wall to the centre (n if |s| <= 1e-12 radius), overlap radius - |s|.
    #[inline(always)]
    pub fn contact(&self, center: DVec3, radius: f64) -> Option<(DVec3, f64)> {
        let s = self.normal.dot(center) - self.offset;
        let d = s.abs();
        // NaN (a centre gone non-finite) is no contact, as in the general test
        if d >= radius || d.is_nan() {
            return None;
        }
        let n = self.normal;
        let normal = if s > 0.0 || d <= 1e-12 * radius {
            n
        } else {
            -n
        };
        Some((normal, radius - d))
    }
}

/// [`sphere_mesh_contacts`], where `in_face[k] = Some(plane)` promises that the centre's
/// projection onto candidate k's plane lies strictly inside that triangle (the caller knows it
/// from [`face_depth`] and a bound on the motion since): its closest point is then the
/// projection (a `Face` hit, [`FacePlane::contact`]), found from the plane alone. Candidates
/// past the end of `in_face` (an empty slice: all) take the general closest-point test.
pub fn sphere_mesh_contacts_in_faces(
    center: DVec3,
    radius: f64,
    meshes: &[TriMesh],
    candidates: &[TriRef],
    in_face: &[Option<FacePlane>],
    out: &mut Vec<WallHit>,
) {
    out.clear();
    if !(radius.is_finite() && radius > 0.0 && center.is_finite()) {
        return;
    }
    for (k, &r) in candidates.iter().enumerate() {
        let Some(m) = meshes.get(r.mesh as usize) else {
            continue;
        };
        let t = r.tri as usize;
        if t >= m.triangles.len() {
            continue;
        }
        if let Some(Some(plane)) = in_face.get(k) {
            if let Some((normal, overlap)) = plane.contact(center, radius) {
                out.push(WallHit {
                    mesh: r.mesh,
                    tri: r.tri,
                    group: m.face_group[t],
                    point: center - (radius - overlap) * normal,
                    normal,
                    overlap,
                    feature: Feature::Face,
                });
            }
            continue;
        }
        // quick reject: farther from the triangle's plane than the radius means farther from
        // the triangle too (exact, no contact is lost)
        if (center - m.vertices[m.triangles[t][0] as usize])
            .dot(m.normals[t])
            .abs()
            >= radius
        {
            continue;
        }
        let [a, b, c] = m.triangle(t);
        let (q, feature) = closest_point_on_triangle(center, a, b, c);
        let d = center.distance(q);
        if d < radius {
            let normal = if d > 1e-12 * radius {
                (center - q) / d
            } else {
                m.normals[t]
            };
            out.push(WallHit {
                mesh: r.mesh,
                tri: r.tri,
                group: m.face_group[t],
                point: q,
                normal,
                overlap: radius - d,
                feature,
            });
        }
    }
    if out.len() <= 1 {
        return;
    }
    out.sort_unstable_by_key(|h| (rank(h.feature), h.mesh, h.tri));
    let tol = POINT_TOL_REL * radius;
    let mut k = 0;
    for i in 0..out.len() {
        let h = out[i];
        let m = &meshes[h.mesh as usize];
        let t = h.tri as usize;
        let local_min = match h.feature {
            Feature::Face => true,
            Feature::Edge(e) => m
                .triangles_sharing_edge(t, e)
                .all(|u| closest_on(m, u, center).distance(h.point) <= tol),
            Feature::Vertex(v) => m
                .triangles_sharing_vertex(t, v)
                .all(|u| closest_on(m, u, center).distance(h.point) <= tol),
        };
        if local_min && out[..k].iter().all(|a| a.point.distance(h.point) > tol) {
            out[k] = h;
            k += 1;
        }
    }
    out.truncate(k);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::vfunnel::VFunnel;
    use rand::{Rng, SeedableRng};

    fn v(x: f64, y: f64, z: f64) -> DVec3 {
        DVec3::new(x, y, z)
    }

    fn all_refs(meshes: &[TriMesh]) -> Vec<TriRef> {
        let mut r = Vec::new();
        for (mi, m) in meshes.iter().enumerate() {
            for t in 0..m.triangles.len() as u32 {
                r.push(TriRef {
                    mesh: mi as u32,
                    tri: t,
                });
            }
        }
        r
    }

    fn contacts(c: DVec3, r: f64, meshes: &[TriMesh]) -> Vec<WallHit> {
        let mut out = Vec::new();
        sphere_mesh_contacts(c, r, meshes, &all_refs(meshes), &mut out);
        out
    }

    /// n x n unit squares on [0,n]^2 at z = 0, each split along its (i+j)-parity diagonal, so
    /// interior vertices have 4 or 8 triangles; plus `jitter` moves interior vertices in-plane.
    fn plane(n: usize, jitter: f64, seed: u64) -> TriMesh {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut p = vec![vec![DVec3::ZERO; n + 1]; n + 1];
        for (i, row) in p.iter_mut().enumerate() {
            for (j, q) in row.iter_mut().enumerate() {
                let inner = i > 0 && j > 0 && i < n && j < n;
                let (dx, dy) = if inner {
                    (
                        rng.gen_range(-jitter..=jitter),
                        rng.gen_range(-jitter..=jitter),
                    )
                } else {
                    (0.0, 0.0)
                };
                *q = v(i as f64 + dx, j as f64 + dy, 0.0);
            }
        }
        let mut t = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (a, b, c, d) = (p[i][j], p[i + 1][j], p[i + 1][j + 1], p[i][j + 1]);
                if (i + j) % 2 == 0 {
                    t.push([a, b, c]);
                    t.push([a, c, d]);
                } else {
                    t.push([a, b, d]);
                    t.push([b, c, d]);
                }
            }
        }
        TriMesh::from_triangles("plane", &t, 1e-9).unwrap()
    }

    /// Regular grid with all diagonals the same way: interior vertices have 6 triangles.
    fn plane6(n: usize) -> TriMesh {
        let mut t = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (x, y) = (i as f64, j as f64);
                t.push([v(x, y, 0.), v(x + 1., y, 0.), v(x + 1., y + 1., 0.)]);
                t.push([v(x, y, 0.), v(x + 1., y + 1., 0.), v(x, y + 1., 0.)]);
            }
        }
        TriMesh::from_triangles("plane6", &t, 1e-9).unwrap()
    }

    /// Box [-1,1]^3, each face an n x n grid of quads split in 2 triangles, outward normals.
    fn cube(n: usize) -> TriMesh {
        let mut t = Vec::new();
        for axis in 0..3 {
            for s in [-1.0, 1.0] {
                let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
                let pt = |a: f64, b: f64| {
                    let mut q = [0.0; 3];
                    q[axis] = s;
                    q[u] = a;
                    q[w] = b;
                    DVec3::from_array(q)
                };
                let h = 2.0 / n as f64;
                for i in 0..n {
                    for j in 0..n {
                        let (a0, b0) = (-1.0 + i as f64 * h, -1.0 + j as f64 * h);
                        let q = [
                            pt(a0, b0),
                            pt(a0 + h, b0),
                            pt(a0 + h, b0 + h),
                            pt(a0, b0 + h),
                        ];
                        let out_n = DVec3::from_array({
                            let mut o = [0.0; 3];
                            o[axis] = s;
                            o
                        });
                        if (q[1] - q[0]).cross(q[2] - q[0]).dot(out_n) > 0.0 {
                            t.push([q[0], q[1], q[2]]);
                            t.push([q[0], q[2], q[3]]);
                        } else {
                            t.push([q[0], q[2], q[1]]);
                            t.push([q[0], q[3], q[2]]);
                        }
                    }
                }
            }
        }
        TriMesh::from_triangles("cube", &t, 1e-12).unwrap()
    }

    #[test]
    fn flat_surface_one_contact_everywhere() {
        let m = [plane6(4)];
        let r = 0.1;
        // Face interior, exactly on a diagonal edge, exactly on an axis edge, exactly on an
        // interior vertex shared by 6 triangles (2,2).
        for c in [
            v(1.3, 1.6, 0.05),
            v(1.5, 1.5, 0.05),
            v(2.0, 1.3, 0.05),
            v(2.0, 2.0, 0.05),
        ] {
            let h = contacts(c, r, &m);
            assert_eq!(h.len(), 1, "{c:?}: {h:?}");
            // Expected from the plane z = 0: overlap r - 0.05, normal +z, foot (x, y, 0).
            assert!((h[0].overlap - 0.05).abs() < 1e-15);
            assert!((h[0].normal - DVec3::Z).length() < 1e-15);
            assert!((h[0].point - v(c.x, c.y, 0.0)).length() < 1e-15);
            assert_eq!(h[0].group, 0);
        }
        let vtx = m[0]
            .vertices
            .iter()
            .position(|&p| p == v(2., 2., 0.))
            .unwrap() as u32;
        assert_eq!(m[0].triangles_at_vertex(vtx).len(), 6);
    }

    #[test]
    fn just_outside_no_contact() {
        let m = [plane6(2)];
        assert!(contacts(v(0.5, 0.3, 0.1 * (1.0 + 1e-12)), 0.1, &m).is_empty());
        assert!(contacts(v(0.5, 0.3, 0.1), 0.1, &m).is_empty()); // touching: strict
        assert!(contacts(v(-0.2, 0.5, 0.0), 0.1, &m).is_empty()); // beyond the border
        assert_eq!(contacts(v(0.5, 0.3, 0.1 * (1.0 - 1e-12)), 0.1, &m).len(), 1);
    }

    #[test]
    fn convex_vertex_of_six_triangles() {
        // Hexagonal pyramid, apex (0,0,0.5), base radius 1 at z = 0.
        let apex = v(0., 0., 0.5);
        let base: Vec<DVec3> = (0..6)
            .map(|k| {
                let a = k as f64 * std::f64::consts::PI / 3.0;
                v(a.cos(), a.sin(), 0.0)
            })
            .collect();
        let t: Vec<[DVec3; 3]> = (0..6).map(|k| [base[k], base[(k + 1) % 6], apex]).collect();
        let m = [TriMesh::from_triangles("pyr", &t, 1e-12).unwrap()];
        let h = contacts(v(0., 0., 0.55), 0.1, &m);
        assert_eq!(h.len(), 1, "{h:?}");
        assert!(matches!(h[0].feature, Feature::Vertex(_)));
        assert!((h[0].overlap - 0.05).abs() < 1e-15);
        // Slightly tilted, still in the apex's normal cone (faces slope 0.5/cos30 -> the cone
        // half angle is ~60 deg): one vertex contact, distance |c - apex|.
        let c = v(0.01, 0.02, 0.56);
        let h = contacts(c, 0.1, &m);
        assert_eq!(h.len(), 1, "{h:?}");
        assert!((h[0].overlap - (0.1 - c.distance(apex))).abs() < 1e-15);
        // Over a face near the apex: one face contact, the neighbours' edge hits rejected.
        let n0 = m[0].normals[0];
        let g = (t[0][0] + t[0][1] + t[0][2]) / 3.0;
        let p = apex + 0.2 * (g - apex);
        let h = contacts(p + 0.05 * n0, 0.1, &m);
        assert_eq!(h.len(), 1, "{h:?}");
        assert_eq!((h[0].tri, h[0].feature), (0, Feature::Face));
    }

    #[test]
    fn convex_ridge_one_contact() {
        // Roof: two planes meeting at the ridge y = 0, z = 0.2, sloping down to z = 0 at y = +-1.
        let t = vec![
            [v(0., 0., 0.2), v(0., -1., 0.), v(2., -1., 0.)],
            [v(0., 0., 0.2), v(2., -1., 0.), v(2., 0., 0.2)],
            [v(0., 0., 0.2), v(2., 0., 0.2), v(2., 1., 0.)],
            [v(0., 0., 0.2), v(2., 1., 0.), v(0., 1., 0.)],
        ];
        let m = [TriMesh::from_triangles("roof", &t, 1e-12).unwrap()];
        let h = contacts(v(1.0, 0.0, 0.25), 0.1, &m);
        assert_eq!(h.len(), 1, "{h:?}");
        assert!(matches!(h[0].feature, Feature::Edge(_)));
        assert!((h[0].point - v(1.0, 0.0, 0.2)).length() < 1e-15);
        // Slightly to one side, still above the ridge's normal cone: 1 edge contact.
        let h = contacts(v(1.0, 0.001, 0.25), 0.1, &m);
        assert_eq!(h.len(), 1, "{h:?}");
        assert_eq!(m[0].num_face_groups(), 2);
    }

    #[test]
    fn concave_corner_two_and_three_contacts() {
        let t = vec![
            // floor z = 0, x,y in [0,1]
            [v(0., 0., 0.), v(1., 0., 0.), v(1., 1., 0.)],
            [v(0., 0., 0.), v(1., 1., 0.), v(0., 1., 0.)],
            // wall x = 0
            [v(0., 0., 0.), v(0., 1., 1.), v(0., 1., 0.)],
            [v(0., 0., 0.), v(0., 0., 1.), v(0., 1., 1.)],
        ];
        let m = [TriMesh::from_triangles("corner", &t, 1e-12).unwrap()];
        let h = contacts(v(0.09, 0.4, 0.08), 0.1, &m);
        assert_eq!(h.len(), 2, "{h:?}");
        let mut ns: Vec<DVec3> = h.iter().map(|x| x.normal).collect();
        ns.sort_by(|a, b| a.x.total_cmp(&b.x));
        assert!((ns[0] - DVec3::Z).length() < 1e-15 && (ns[1] - DVec3::X).length() < 1e-15);
        // Exactly over the floor's diagonal too (x = y): still 2.
        assert_eq!(contacts(v(0.09, 0.09, 0.08), 0.1, &m).len(), 2);
        // Inside a box corner: 3 faces.
        let b = [cube(2)];
        let h = contacts(v(-0.95, -0.95, -0.95), 0.1, &b);
        assert_eq!(h.len(), 3, "{h:?}");
        assert!(h.iter().all(|x| (x.overlap - 0.05).abs() < 1e-14));
    }

    #[test]
    fn random_flat_jittered_plane() {
        let m = [plane(5, 0.3, 11)];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut out = Vec::new();
        let refs = all_refs(&m);
        for _ in 0..2000 {
            let r = rng.gen_range(0.05..0.4);
            let c = v(
                rng.gen_range(0.5..4.5),
                rng.gen_range(0.5..4.5),
                rng.gen_range(-r..r),
            );
            sphere_mesh_contacts(c, r, &m, &refs, &mut out);
            // Plane z = 0 (independent closed form): one contact, overlap r - |z|.
            assert_eq!(out.len(), 1, "{c:?} r={r}: {out:?}");
            assert!((out[0].overlap - (r - c.z.abs())).abs() < 1e-12);
            assert!((out[0].point - v(c.x, c.y, 0.0)).length() < 1e-12);
        }
    }

    #[test]
    fn face_depth_is_the_distance_to_the_nearest_edge_line_inside() {
        let (a, b, c) = (v(0., 0., 0.), v(4., 0., 0.), v(0., 3., 0.));
        let n = DVec3::Z;
        // inside: nearest edge is y = 0 at 0.5 (the others: x = 0 at 1, hypotenuse at 1.6)
        assert!((face_depth(v(1.0, 0.5, 7.0), a, b, c, n) - 0.5).abs() < 1e-15);
        assert!((face_depth(v(1.0, 1.0, -2.0), a, b, c, n) - 1.0).abs() < 1e-15);
        // outside: negative, the distance beyond the edge line
        assert!((face_depth(v(1.0, -0.25, 0.0), a, b, c, n) + 0.25).abs() < 1e-15);
        assert!(face_depth(v(3.0, 3.0, 0.0), a, b, c, n) < 0.0);
    }

    /// Candidates marked as in their face (from `face_depth` > 0 at the centre) give the same
    /// contacts as the general test, in the same order, up to round-off; on a cube, whose edges
    /// and corners put the other candidates through the general test beside them.
    #[test]
    fn contacts_in_faces_match_the_general_test() {
        let m = [cube(3)];
        let refs = all_refs(&m);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut general, mut fast) = (Vec::new(), Vec::new());
        let (mut marked, mut hits) = (0, 0);
        for _ in 0..4000 {
            let r = rng.gen_range(0.05..0.3);
            let c = v(
                rng.gen_range(-1.4..1.4),
                rng.gen_range(-1.4..1.4),
                rng.gen_range(-1.4..1.4),
            );
            let in_face: Vec<Option<FacePlane>> = refs
                .iter()
                .map(|t| {
                    let tri = t.tri as usize;
                    let [a, b, q] = m[0].triangle(tri);
                    let inside = face_depth(c, a, b, q, m[0].normals[tri]) > 0.0;
                    inside.then(|| FacePlane::of(&m[0], tri))
                })
                .collect();
            sphere_mesh_contacts(c, r, &m, &refs, &mut general);
            sphere_mesh_contacts_in_faces(c, r, &m, &refs, &in_face, &mut fast);
            assert_eq!(general.len(), fast.len(), "{c:?} {r}");
            for (g, f) in general.iter().zip(&fast) {
                assert_eq!((g.mesh, g.tri, g.feature), (f.mesh, f.tri, f.feature));
                assert!((g.overlap - f.overlap).abs() <= 1e-14, "{g:?} {f:?}");
                assert!((g.normal - f.normal).length() <= 1e-12, "{g:?} {f:?}");
                assert!((g.point - f.point).length() <= 1e-14, "{g:?} {f:?}");
                marked += in_face[f.tri as usize].is_some() as usize;
            }
            hits += fast.len();
        }
        assert!(marked > hits / 2 && hits > 1000, "{marked} of {hits}");
    }

    #[test]
    fn random_cube_outside_and_inside() {
        let m = [cube(3)];
        let refs = all_refs(&m);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut out = Vec::new();
        let grid_lines = [-1.0, -1.0 / 3.0, 1.0 / 3.0, 1.0];
        let (mut n_out, mut n_in) = (0, 0);
        for it in 0..4000 {
            let r = rng.gen_range(0.05..0.3);
            let mut c = v(
                rng.gen_range(-1.4..1.4),
                rng.gen_range(-1.4..1.4),
                rng.gen_range(-1.4..1.4),
            );
            // A third of the samples snap coordinates onto face-grid lines and box edges
            // (exact ties between triangles).
            if it % 3 == 0 {
                for k in 0..3 {
                    if rng.gen_bool(0.5) {
                        c[k] = grid_lines[rng.gen_range(0..4)];
                    }
                }
            }
            sphere_mesh_contacts(c, r, &m, &refs, &mut out);
            let inside = c.abs().max_element() < 1.0;
            if !inside {
                // Outside a convex set: a unique closest point clamp(c) (closed form).
                let q = c.clamp(DVec3::splat(-1.0), DVec3::splat(1.0));
                let d = c.distance(q);
                if d < r * (1.0 - 1e-9) && d > 1e-9 {
                    n_out += 1;
                    assert_eq!(out.len(), 1, "outside {c:?} r={r}: {out:?}");
                    assert!((out[0].point - q).length() < 1e-12);
                    assert!((out[0].overlap - (r - d)).abs() < 1e-12);
                } else if d > r * (1.0 + 1e-9) {
                    assert!(out.is_empty());
                }
            } else {
                // Inside: one contact per face plane closer than r (projection of c).
                let mut expect = 0;
                let mut ambiguous = false;
                for k in 0..3 {
                    for s in [-1.0, 1.0] {
                        let d = 1.0 - s * c[k];
                        ambiguous |= (d - r).abs() < 1e-9 * r || d < 1e-9;
                        if d < r {
                            expect += 1;
                            let mut q = c;
                            q[k] = s;
                            assert!(out.iter().any(|h| (h.point - q).length() < 1e-12
                                && (h.overlap - (r - d)).abs() < 1e-12));
                        }
                    }
                }
                if !ambiguous {
                    n_in += (expect > 0) as usize;
                    assert_eq!(out.len(), expect, "inside {c:?} r={r}: {out:?}");
                }
            }
        }
        // Enough of both kinds were exercised.
        assert!(n_out > 100 && n_in > 100, "{n_out} {n_in}");
    }

    #[test]
    fn funnel_gate_corner_and_no_alloc_growth() {
        let f = VFunnel::default();
        let meshes = [f.walls_mesh().unwrap(), f.gate_mesh().unwrap()];
        let refs = all_refs(&meshes);
        let mut out = Vec::with_capacity(8);
        // Sphere in the outlet's bottom corner (x = 0.015, y = 0.015, z = 0): concave 3-face
        // corner between the gate, the outlet wall and a flat wall.
        let c = v(0.0145, 0.0145, 0.0005);
        sphere_mesh_contacts(c, 0.001, &meshes, &refs, &mut out);
        assert_eq!(out.len(), 3, "{out:?}");
        assert!(out.iter().all(|h| (h.overlap - 0.0005).abs() < 1e-12));
        assert_eq!(out.iter().filter(|h| h.mesh == 1).count(), 1);
        let cap = out.capacity();
        sphere_mesh_contacts(v(0.0, 0.0, 0.1), 0.001, &meshes, &refs, &mut out);
        assert!(out.is_empty());
        assert_eq!(out.capacity(), cap);
    }
}
