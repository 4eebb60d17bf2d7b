//! The mortar V-funnel: a wedge-shaped box with a rectangular outlet, open at the top.
//!
//! Coordinates (m): origin at the centre of the outlet's lower end, z up, x along the width,
//! y along the thickness (flat walls at y = +-thickness/2). Profile in the x-z plane
//! (half width `h(z)`):
//! * outlet, 0 <= z <= z1 = outlet_height: h = outlet_width/2;
//! * wedge, z1 <= z <= z2 = z1 + wedge_height: h = w_o + (w_t - w_o)(z - z1)/wedge_height, with
//!   w_o = outlet_width/2, w_t = top_width/2;
//! * extension, z2 <= z <= z_top = z2 + extension_height: h = w_t.
//!
//! The interior is { |x| <= h(z), |y| <= thickness/2, 0 <= z <= z_top }. Wall normals point INTO
//! the interior (towards the particles); the gate normal is +z.

use glam::DVec3;

use crate::geometry::error::GeometryError;
use crate::geometry::mesh::TriMesh;

/// Relative extra clearance added by [`VFunnel::lattice_sites`] to `radius_max` so that
/// inserted spheres do not touch the walls exactly.
pub const LATTICE_CLEARANCE_REL: f64 = 1e-6;

/// V-funnel dimensions, m. Defaults (from the project brief, mortar V-funnel): top 270 mm x
/// 30 mm, wedge 240 mm high, outlet 30 x 30 mm with a 30 mm vertical section, no extension.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VFunnel {
    pub top_width: f64,
    pub thickness: f64,
    pub wedge_height: f64,
    pub outlet_width: f64,
    pub outlet_height: f64,
    /// Optional vertical straight section above the wedge top (same width as the top); 0 = none.
    pub extension_height: f64,
}

impl Default for VFunnel {
    fn default() -> Self {
        VFunnel {
            top_width: 0.27,
            thickness: 0.03,
            wedge_height: 0.24,
            outlet_width: 0.03,
            outlet_height: 0.03,
            extension_height: 0.0,
        }
    }
}

/// Closest distance from 2-D point (x, z) to segment p0-p1 (in the x-z plane).
fn seg_dist(x: f64, z: f64, p0: (f64, f64), p1: (f64, f64)) -> f64 {
    let (dx, dz) = (p1.0 - p0.0, p1.1 - p0.1);
    let (px, pz) = (x - p0.0, z - p0.1);
    let l2 = dx * dx + dz * dz;
    let s = if l2 > 0.0 {
        ((px * dx + pz * dz) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((px - s * dx).powi(2) + (pz - s * dz).powi(2)).sqrt()
}

impl VFunnel {
    /// Checks every field; the error names the field and the expected range.
    pub fn validate(&self) -> Result<(), String> {
        let pos = [
            ("top_width", self.top_width),
            ("thickness", self.thickness),
            ("wedge_height", self.wedge_height),
            ("outlet_width", self.outlet_width),
            ("outlet_height", self.outlet_height),
        ];
        for (name, x) in pos {
            if !(x.is_finite() && x > 0.0) {
                return Err(format!(
                    "VFunnel.{name}: expected a finite length > 0 m, got {x}"
                ));
            }
        }
        if !(self.extension_height.is_finite() && self.extension_height >= 0.0) {
            return Err(format!(
                "VFunnel.extension_height: expected a finite length >= 0 m, got {}",
                self.extension_height
            ));
        }
        if self.top_width < self.outlet_width {
            return Err(format!(
                "VFunnel.top_width: expected >= outlet_width ({} m), got {} m",
                self.outlet_width, self.top_width
            ));
        }
        Ok(())
    }

    fn checked(&self) -> Result<(), GeometryError> {
        self.validate()
            .map_err(|msg| GeometryError::InvalidParameter {
                field: "VFunnel".into(),
                expected: "valid funnel dimensions".into(),
                got: msg,
            })
    }

    /// z of the wedge top, m.
    pub fn z_wedge_top(&self) -> f64 {
        self.outlet_height + self.wedge_height
    }

    /// z of the open top, m.
    pub fn z_top(&self) -> f64 {
        self.outlet_height + self.wedge_height + self.extension_height
    }

    /// Half width h(z) of the interior (m), see the module doc. Clamped outside [0, z_top]:
    /// outlet half width below 0, top half width above z_top.
    pub fn half_width_at(&self, z: f64) -> f64 {
        let (wo, wt) = (0.5 * self.outlet_width, 0.5 * self.top_width);
        if z <= self.outlet_height {
            wo
        } else if z >= self.z_wedge_top() {
            wt
        } else {
            wo + (wt - wo) * (z - self.outlet_height) / self.wedge_height
        }
    }

    /// True if `p` is in the interior with clearance >= `margin` (m; negative treated as 0)
    /// from every side wall (exact Euclidean distance to the wall segments, so the kinks at
    /// the wedge ends are handled), from the flat walls, from the gate plane z = 0 and from the
    /// top z = z_top.
    pub fn contains(&self, p: DVec3, margin: f64) -> bool {
        let m = margin.max(0.0);
        if !p.is_finite() {
            return false;
        }
        let (x, z) = (p.x.abs(), p.z);
        if z < m || z > self.z_top() - m || p.y.abs() > 0.5 * self.thickness - m {
            return false;
        }
        if x > self.half_width_at(z) {
            return false;
        }
        let (wo, wt) = (0.5 * self.outlet_width, 0.5 * self.top_width);
        let (z1, z2, z3) = (self.outlet_height, self.z_wedge_top(), self.z_top());
        // The mirrored walls at x < 0 are farther from (|x|, z) than these.
        seg_dist(x, z, (wo, 0.0), (wo, z1)) >= m
            && seg_dist(x, z, (wo, z1), (wt, z2)) >= m
            && (z3 <= z2 || seg_dist(x, z, (wt, z2), (wt, z3)) >= m)
    }

    /// Interior volume below height `z` (m^3), `z` clamped to [0, z_top]:
    /// V(z) = T * integral_0^z 2 h(s) ds, pieces: rectangle 2 w_o z (outlet), trapezoid
    /// (h(z1) + h(z)) (z - z1) (wedge), rectangle 2 w_t (z - z2) (extension).
    /// Full default funnel: 0.03 * (0.03*0.03 + 0.15*0.24) = 1.107e-3 m^3.
    pub fn interior_volume_below(&self, z: f64) -> f64 {
        let z = z.clamp(0.0, self.z_top());
        let (z1, z2) = (self.outlet_height, self.z_wedge_top());
        let wo = 0.5 * self.outlet_width;
        let mut area = 2.0 * wo * z.min(z1);
        if z > z1 {
            let zw = z.min(z2);
            area += (self.half_width_at(z1) + self.half_width_at(zw)) * (zw - z1);
        }
        if z > z2 {
            area += self.top_width * (z - z2);
        }
        area * self.thickness
    }

    /// Side walls (open at top and bottom): two flat walls y = +-T/2 (outlet rectangle +
    /// trapezoid + extension rectangle), two inclined walls, two vertical outlet walls
    /// x = +-w_o, and the extension walls x = +-w_t if `extension_height > 0`. Normals point
    /// into the interior. Welded (tolerance 1e-9 * top_width), so shared edges are shared
    /// vertex pairs. Name "funnel_walls". Errors if `validate` fails.
    pub fn walls_mesh(&self) -> Result<TriMesh, GeometryError> {
        self.checked()?;
        let (wo, wt, hy) = (
            0.5 * self.outlet_width,
            0.5 * self.top_width,
            0.5 * self.thickness,
        );
        let (z1, z2, z3) = (self.outlet_height, self.z_wedge_top(), self.z_top());
        let ext = z3 > z2;
        let v = DVec3::new;
        let mut t: Vec<[DVec3; 3]> = Vec::with_capacity(16);
        for s in [-1.0, 1.0] {
            // Flat wall at y = s*hy, inward normal -s y.
            let y = s * hy;
            let inn = v(0.0, -s, 0.0);
            push_quad(
                &mut t,
                [v(-wo, y, 0.0), v(wo, y, 0.0), v(wo, y, z1), v(-wo, y, z1)],
                inn,
            );
            push_quad(
                &mut t,
                [v(-wo, y, z1), v(wo, y, z1), v(wt, y, z2), v(-wt, y, z2)],
                inn,
            );
            if ext {
                push_quad(
                    &mut t,
                    [v(-wt, y, z2), v(wt, y, z2), v(wt, y, z3), v(-wt, y, z3)],
                    inn,
                );
            }
        }
        for s in [-1.0, 1.0] {
            // Side walls at x = s*h(z); inward is -s x (tilted up for the wedge).
            let inn = v(-s, 0.0, 0.0);
            let (xo, xt) = (s * wo, s * wt);
            push_quad(
                &mut t,
                [
                    v(xo, -hy, 0.0),
                    v(xo, hy, 0.0),
                    v(xo, hy, z1),
                    v(xo, -hy, z1),
                ],
                inn,
            );
            let inn_w = v(-s * self.wedge_height, 0.0, wt - wo).normalize();
            push_quad(
                &mut t,
                [v(xo, -hy, z1), v(xo, hy, z1), v(xt, hy, z2), v(xt, -hy, z2)],
                inn_w,
            );
            if ext {
                push_quad(
                    &mut t,
                    [v(xt, -hy, z2), v(xt, hy, z2), v(xt, hy, z3), v(xt, -hy, z3)],
                    inn,
                );
            }
        }
        TriMesh::from_triangles("funnel_walls", &t, 1e-9 * self.top_width)
    }

    /// Gate: rectangle |x| <= w_o, |y| <= T/2 at z = 0 (2 triangles), normal +z, name "gate".
    pub fn gate_mesh(&self) -> Result<TriMesh, GeometryError> {
        self.checked()?;
        let (wo, hy) = (0.5 * self.outlet_width, 0.5 * self.thickness);
        let v = DVec3::new;
        let mut t = Vec::with_capacity(2);
        push_quad(
            &mut t,
            [
                v(-wo, -hy, 0.0),
                v(wo, -hy, 0.0),
                v(wo, hy, 0.0),
                v(-wo, hy, 0.0),
            ],
            DVec3::Z,
        );
        TriMesh::from_triangles("gate", &t, 1e-9 * self.top_width)
    }

    /// Insertion sites on a simple cubic lattice of pitch `spacing` (m) inside the interior,
    /// with clearance `radius_max * (1 + LATTICE_CLEARANCE_REL)` from walls, gate and top, and
    /// z <= `z_max`; sorted by z, then x, then y (ascending). Lattice: y sites centred on 0
    /// (as many as fit the thickness); x sites at i*spacing or (i+1/2)*spacing, whichever puts
    /// the most sites across the outlet; z from the lowest admissible level upwards.
    /// Empty for non-positive/non-finite arguments. Sites are pairwise >= `spacing` apart, so
    /// spheres of radius <= spacing/2 placed there do not overlap. At most `limit` sites, the
    /// lowest (the listing stops there: a fill of 200,000 spheres need not list the funnel's
    /// every site).
    pub fn lattice_sites(
        &self,
        radius_max: f64,
        spacing: f64,
        z_max: f64,
        limit: usize,
    ) -> Vec<DVec3> {
        let mut out = Vec::new();
        if !(radius_max.is_finite() && radius_max >= 0.0 && spacing.is_finite() && spacing > 0.0)
            || self.validate().is_err()
            || z_max.is_nan()
        {
            return out;
        }
        let clr = radius_max * (1.0 + LATTICE_CLEARANCE_REL);
        let ly = 0.5 * self.thickness - clr;
        if ly < 0.0 {
            return out;
        }
        let ny = (2.0 * ly / spacing).floor() as i64 + 1;
        let y0 = -0.5 * (ny - 1) as f64 * spacing;
        let lx_out = 0.5 * self.outlet_width - clr;
        let nx_out = if lx_out >= 0.0 {
            (2.0 * lx_out / spacing).floor() as i64 + 1
        } else {
            1
        };
        let xoff = if nx_out % 2 == 1 { 0.0 } else { 0.5 };
        let imax = (0.5 * self.top_width / spacing).ceil() as i64 + 1;
        let zhi = z_max.min(self.z_top() - clr);
        let mut k = 0i64;
        loop {
            let z = clr + k as f64 * spacing;
            if z > zhi {
                break;
            }
            for i in -imax..=imax {
                let x = (i as f64 + xoff) * spacing;
                for j in 0..ny {
                    let p = DVec3::new(x, y0 + j as f64 * spacing, z);
                    if self.contains(p, clr) {
                        if out.len() == limit {
                            return out;
                        }
                        out.push(p);
                    }
                }
            }
            k += 1;
        }
        out
    }
}

/// Two triangles (a,b,c), (a,c,d) of the convex quad a-b-c-d, wound so that their normal
/// has a positive component along `inward`.
fn push_quad(t: &mut Vec<[DVec3; 3]>, q: [DVec3; 4], inward: DVec3) {
    let [a, b, c, d] = q;
    if (b - a).cross(c - a).dot(inward) >= 0.0 {
        t.push([a, b, c]);
        t.push([a, c, d]);
    } else {
        t.push([a, c, b]);
        t.push([a, d, c]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::collections::HashMap;

    fn with_ext() -> VFunnel {
        VFunnel {
            extension_height: 0.05,
            ..VFunnel::default()
        }
    }

    #[test]
    fn validate_names_fields() {
        assert!(VFunnel::default().validate().is_ok());
        let f = VFunnel {
            thickness: -1.0,
            ..VFunnel::default()
        };
        assert!(f.validate().unwrap_err().contains("thickness"));
        let f = VFunnel {
            extension_height: f64::NAN,
            ..VFunnel::default()
        };
        assert!(f.validate().unwrap_err().contains("extension_height"));
        let f = VFunnel {
            top_width: 0.01,
            ..VFunnel::default()
        };
        assert!(f.validate().unwrap_err().contains("top_width"));
        assert!(f
            .walls_mesh()
            .unwrap_err()
            .to_string()
            .contains("top_width"));
    }

    /// Edge use counts of the welded union walls + gate.
    fn edge_counts(f: &VFunnel) -> (TriMesh, HashMap<(u32, u32), usize>) {
        let w = f.walls_mesh().unwrap();
        let g = f.gate_mesh().unwrap();
        let mut tris: Vec<[DVec3; 3]> = (0..w.triangles.len()).map(|t| w.triangle(t)).collect();
        tris.extend((0..g.triangles.len()).map(|t| g.triangle(t)));
        let m = TriMesh::from_triangles("all", &tris, 1e-12).unwrap();
        let mut c = HashMap::new();
        for tri in &m.triangles {
            for e in 0..3 {
                let (a, b) = (tri[e], tri[(e + 1) % 3]);
                *c.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        (m, c)
    }

    #[test]
    fn walls_plus_gate_is_open_box() {
        for f in [VFunnel::default(), with_ext()] {
            let (m, c) = edge_counts(&f);
            let zt = f.z_top();
            let mut rim = 0;
            for (&(a, b), &n) in &c {
                let (pa, pb) = (m.vertices[a as usize], m.vertices[b as usize]);
                let on_rim = pa.z == zt && pb.z == zt;
                if on_rim {
                    assert_eq!(n, 1, "rim edge {pa:?}-{pb:?}");
                    rim += 1;
                } else {
                    assert_eq!(n, 2, "edge {pa:?}-{pb:?} used {n} times");
                }
            }
            // Top rim: 2 long edges (flat walls, one triangle edge each) + 2 short (side walls).
            assert_eq!(rim, 4);
            let w = f.walls_mesh().unwrap();
            let ext = f.extension_height > 0.0;
            // 2 flat + 2 outlet + 2 inclined (+2 extension) groups.
            assert_eq!(w.num_face_groups(), if ext { 8 } else { 6 });
            assert_eq!(w.triangles.len(), if ext { 24 } else { 16 });
            let (lo, hi) = w.bounding_box();
            assert_eq!((lo.z, hi.z), (0.0, zt));
            assert_eq!((lo.x, hi.x), (-0.135, 0.135));
        }
    }

    #[test]
    fn normals_point_inward() {
        for f in [VFunnel::default(), with_ext()] {
            for m in [f.walls_mesh().unwrap(), f.gate_mesh().unwrap()] {
                for t in 0..m.triangles.len() {
                    let [a, b, c] = m.triangle(t);
                    let g = (a + b + c) / 3.0;
                    let n = m.normals[t];
                    // 1 mm along the normal is inside (and 1 mm against it is not).
                    assert!(f.contains(g + 1e-3 * n, 0.0), "{} tri {t}", m.name);
                    assert!(!f.contains(g - 1e-3 * n, 0.0), "{} tri {t}", m.name);
                }
            }
            let g = f.gate_mesh().unwrap();
            assert!(g.normals.iter().all(|&n| n == DVec3::Z));
            assert_eq!(g.name, "gate");
        }
    }

    #[test]
    fn volume_closed_form() {
        let f = VFunnel::default();
        // Hand computation: T*(w*h_o + (w_o+w_t)/2 * h_w) = 0.03*(0.0009 + 0.15*0.24) = 1.107e-3.
        assert!((f.interior_volume_below(1.0) - 1.107e-3).abs() < 1e-15);
        // Below the wedge middle z = 0.15 (width 0.15 there):
        // 0.03*(0.0009 + (0.03+0.15)/2*0.12) = 0.03*0.0117 = 3.51e-4.
        assert!((f.interior_volume_below(0.15) - 3.51e-4).abs() < 1e-15);
        // In the outlet: 0.03*0.03*0.01 = 9e-6.
        assert!((f.interior_volume_below(0.01) - 9e-6).abs() < 1e-18);
        assert_eq!(f.interior_volume_below(-1.0), 0.0);
        // Extension adds 0.27*0.03*0.05 = 4.05e-4.
        assert!((with_ext().interior_volume_below(9.0) - (1.107e-3 + 4.05e-4)).abs() < 1e-15);
    }

    #[test]
    fn volume_monte_carlo() {
        let f = with_ext();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
        let (hx, hy, zt) = (0.135, 0.015, f.z_top());
        let n = 200_000;
        let mut inside = 0usize;
        for _ in 0..n {
            let p = DVec3::new(
                rng.gen_range(-hx..hx),
                rng.gen_range(-hy..hy),
                rng.gen_range(0.0..zt),
            );
            inside += f.contains(p, 0.0) as usize;
        }
        let vb = 2.0 * hx * 2.0 * hy * zt;
        let frac = inside as f64 / n as f64;
        let exact = f.interior_volume_below(zt) / vb;
        // Binomial standard error sqrt(p(1-p)/n) ~ 1.1e-3; allow 5 sigma.
        let se = (exact * (1.0 - exact) / n as f64).sqrt();
        assert!((frac - exact).abs() < 5.0 * se, "{frac} vs {exact}");
        // Partial heights too, with margin: volume with clearance is smaller.
        assert!(!f.contains(DVec3::new(0.0, 0.0, 0.0005), 0.001));
        assert!(f.contains(DVec3::new(0.0, 0.0, 0.0015), 0.001));
        // Just above the outlet kink: h(0.031) = 0.015 + 0.12*0.001/0.24 = 0.0155, so x = 0.0152
        // is inside, but only ~3e-4 m from the inclined wall: not inside with a 1 mm margin.
        assert!(f.contains(DVec3::new(0.0152, 0.0, 0.031), 0.0));
        assert!(!f.contains(DVec3::new(0.0152, 0.0, 0.031), 1e-3));
    }

    #[test]
    fn lattice_sites_clear_and_separated() {
        let f = VFunnel::default();
        let (r, s) = (0.002, 0.0045);
        let sites = f.lattice_sites(r, s, 0.12, usize::MAX);
        assert!(sites.len() > 100, "{}", sites.len());
        for w in sites.windows(2) {
            let (a, b) = (w[0], w[1]);
            assert!((a.z, a.x, a.y) < (b.z, b.x, b.y), "not sorted");
        }
        for &p in &sites {
            assert!(f.contains(p, r), "{p:?}");
            assert!(p.z <= 0.12);
        }
        // a limited listing is the full listing's start
        assert_eq!(f.lattice_sites(r, s, 0.12, 57), sites[..57]);
        assert_eq!(f.lattice_sites(r, s, 0.12, sites.len() + 1), sites);
        for i in 0..sites.len() {
            for j in (i + 1)..sites.len() {
                // Lattice points: distances are multiples of s up to round-off (1e-12 m).
                assert!(sites[i].distance(sites[j]) >= s - 1e-12);
            }
        }
        // Outlet: clear half width 0.015 - 0.002 = 0.013 -> floor(0.026/0.0045)+1 = 6 columns
        // (even -> half-offset lattice), thickness also 6 rows: 36 sites on the lowest level.
        let low = sites.iter().filter(|p| p.z == sites[0].z).count();
        assert_eq!(low, 36);
        assert!(f.lattice_sites(0.02, s, 1.0, usize::MAX).is_empty());
        assert!(f.lattice_sites(r, -1.0, 1.0, usize::MAX).is_empty());
    }
}
