//! Wall contacts of the spheres whose candidate row is a single triangle deep in its face
//! (about five in six of the spheres near the funnel's walls): their contact, if any, is the
//! plane's ([`FacePlane::contact`]) until the next rebuild, so each such sphere gets a slot
//! that keeps the plane and the contact's history from step to step, as the neighbour list
//! keeps a pair's. The force pass then reads no list of the last step's contacts for them and
//! writes none: it tests the plane, runs the law on the slot's history, and resets the history
//! when the sphere does not touch (a new contact starts without history, as in LIGGGHTS and as
//! [`super::walls::WallPass::for_each_contact`] gives it).
//!
//! Same contacts, histories and sums as the general path gives these spheres: the slot is
//! made exactly where that path takes its plane branch, and a rebuild moves the histories
//! between the slots and the general contact list by (sphere, history key).

use super::walls::WallContact;
use crate::geometry::contact::FacePlane;
use glam::DVec3;

/// The slots, in increasing sphere order (built at each rebuild of the candidate rows). The
/// planes are kept by component, for the vector kernel's loads.
#[derive(Debug, Default)]
pub struct FaceSlots<H> {
    pub(super) particle: Vec<u32>,
    normal: [Vec<f64>; 3],
    /// n . a (m); +inf once the slot's mesh is inactive (a gate opened): no contact then
    offset: Vec<f64>,
    /// the history key of the face group (as [`WallContact::key`])
    key: Vec<u32>,
    mesh: Vec<u32>,
    hist: Vec<H>,
    /// overlap at the last force pass (m), 0 where the sphere did not touch
    overlap: Vec<f64>,
}

/// One thread's share of the slots: those of its spheres.
pub struct SlotsPart<'a, H> {
    pub(super) particle: &'a [u32],
    pub(super) normal: [&'a [f64]; 3],
    pub(super) offset: &'a [f64],
    pub(super) hist: &'a mut [H],
    pub(super) overlap: &'a mut [f64],
}

impl<H: Copy + Default> FaceSlots<H> {
    pub(super) fn len(&self) -> usize {
        self.particle.len()
    }

    pub(super) fn clear(&mut self) {
        self.particle.clear();
        self.normal.iter_mut().for_each(Vec::clear);
        self.offset.clear();
        self.key.clear();
        self.mesh.clear();
        self.hist.clear();
        self.overlap.clear();
    }

    /// A slot for sphere `particle` (after those of smaller spheres), without history yet.
    pub(super) fn push(&mut self, particle: u32, plane: FacePlane, key: u32, mesh: u32) {
        self.particle.push(particle);
        for (a, n) in self.normal.iter_mut().enumerate() {
            n.push(plane.normal[a]);
        }
        self.offset.push(plane.offset);
        self.key.push(key);
        self.mesh.push(mesh);
        self.hist.push(H::default());
        self.overlap.push(0.0);
    }

    /// The slots of inactive meshes touch nothing from now on (their rows serve until the
    /// next rebuild, which drops them): an infinite offset puts their plane out of reach.
    pub(super) fn deactivate(&mut self, mesh_active: &[bool]) {
        for (off, &m) in self.offset.iter_mut().zip(&self.mesh) {
            if !mesh_active[m as usize] {
                *off = f64::INFINITY;
            }
        }
    }

    /// The contact of slot `k` at the last force pass, if its sphere touched.
    fn contact(&self, k: usize) -> Option<WallContact<H>> {
        (self.overlap[k] > 0.0).then(|| WallContact {
            particle: self.particle[k],
            key: self.key[k],
            overlap: self.overlap[k],
            hist: self.hist[k],
        })
    }

    /// The contacts of the last force pass, in sphere order.
    pub(super) fn contacts(&self) -> impl Iterator<Item = WallContact<H>> + '_ {
        (0..self.len()).filter_map(|k| self.contact(k))
    }

    /// How many slots touched at the last force pass.
    pub(super) fn contact_count(&self) -> usize {
        self.overlap.iter().filter(|&&o| o > 0.0).count()
    }

    /// Each slot takes the history of its sphere's first contact in `contacts` (sorted by
    /// sphere) with its key, as the general path's look-up in the last step's list would; the
    /// slot spheres' contacts leave `contacts`.
    pub(super) fn take_histories(&mut self, contacts: &mut Vec<WallContact<H>>) {
        let (mut k, mut kept, mut taken) = (0, 0, false);
        for r in 0..contacts.len() {
            let c = contacts[r];
            while k < self.len() && self.particle[k] < c.particle {
                (k, taken) = (k + 1, false);
            }
            if k < self.len() && self.particle[k] == c.particle {
                if !taken && c.key == self.key[k] {
                    (self.hist[k], self.overlap[k], taken) = (c.hist, c.overlap, true);
                }
                continue;
            }
            contacts[kept] = c;
            kept += 1;
        }
        contacts.truncate(kept);
    }

    /// The slots of spheres `< at` and those of the others.
    pub(super) fn split(&mut self, at: usize) -> (SlotsPart<'_, H>, SlotsPart<'_, H>) {
        let cut = self.particle.partition_point(|&p| (p as usize) < at);
        let (pa, pb) = self.particle.split_at(cut);
        let [(xa, xb), (ya, yb), (za, zb)] = self.normal.each_ref().map(|n| n.split_at(cut));
        let (fa, fb) = self.offset.split_at(cut);
        let (ha, hb) = self.hist.split_at_mut(cut);
        let (oa, ob) = self.overlap.split_at_mut(cut);
        let part = |particle, normal, offset, hist, overlap| SlotsPart {
            particle,
            normal,
            offset,
            hist,
            overlap,
        };
        let a = part(pa, [xa, ya, za], fa, ha, oa);
        (a, part(pb, [xb, yb, zb], fb, hb, ob))
    }
}

impl<H: Copy + Default> SlotsPart<'_, H> {
    /// Tests each slot's plane at the spheres' centres now: `f(sphere, normal, overlap,
    /// history)` for each that touches (normal from the wall to the centre, overlap in m; `f`
    /// may update the history), in sphere order; the others' histories are reset. A centre
    /// gone non-finite gives no contact ([`FacePlane::contact`]).
    #[inline(always)]
    pub fn for_each_touching(
        &mut self,
        pos: &[DVec3],
        radius: &[f64],
        mut f: impl FnMut(usize, DVec3, f64, &mut H),
    ) {
        for k in 0..self.particle.len() {
            let i = self.particle[k] as usize;
            let [x, y, z] = self.normal.map(|n| n[k]);
            let plane = FacePlane {
                normal: DVec3::new(x, y, z),
                offset: self.offset[k],
            };
            match plane.contact(pos[i], radius[i]) {
                Some((normal, overlap)) => {
                    self.overlap[k] = overlap;
                    f(i, normal, overlap, &mut self.hist[k]);
                }
                None => {
                    self.overlap[k] = 0.0;
                    self.hist[k] = H::default();
                }
            }
        }
    }
}
