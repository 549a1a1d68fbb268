//! Triangle meshes of the containers with a bounding-volume hierarchy.
//!
//! Ray/triangle intersection is Möller–Trumbore [MollerTrumbore]; the BVH is a binary
//! tree split at the centroid median of the longest axis (cheap to build for the few
//! thousand triangles of a container; SAH [BVH] would not pay off at this size). Shading
//! normals are the analytic normals of the solid at the vertices, interpolated
//! barycentrically, so that ground-truth normals follow the true surface, not the facets.

use crate::math::Ray;
use crate::shape::{ContainerSpec, Part, outline};
use a4t_core::geometry::Vec3;

/// One triangle with its vertex normals and the surface part it belongs to.
#[derive(Debug, Clone, Copy)]
pub struct Tri {
    /// First vertex.
    pub v0: Vec3,
    /// `v1 − v0`.
    pub e1: Vec3,
    /// `v2 − v0`.
    pub e2: Vec3,
    /// Vertex normals (unit, pointing out of the solid).
    pub n: [Vec3; 3],
    /// Surface part.
    pub part: Part,
}

impl Tri {
    fn new(a: (Vec3, Vec3), b: (Vec3, Vec3), c: (Vec3, Vec3), part: Part) -> Option<Self> {
        let e1 = b.0 - a.0;
        let e2 = c.0 - a.0;
        (e1.cross(e2).len() > 1e-14).then_some(Tri {
            v0: a.0,
            e1,
            e2,
            n: [a.1, b.1, c.1],
            part,
        })
    }

    /// The three vertices.
    pub fn vertices(&self) -> [Vec3; 3] {
        [self.v0, self.v0 + self.e1, self.v0 + self.e2]
    }

    /// Möller–Trumbore: distance and barycentrics `(t, u, v)` of the hit in `(tmin, tmax)`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f64, tmax: f64) -> Option<(f64, f64, f64)> {
        let p = ray.d.cross(self.e2);
        let det = self.e1.dot(p);
        if det.abs() < 1e-18 {
            return None;
        }
        let inv = 1.0 / det;
        let s = ray.o - self.v0;
        let u = s.dot(p) * inv;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = s.cross(self.e1);
        let v = ray.d.dot(q) * inv;
        if v < 0.0 || u + v > 1.0 {
            return None;
        }
        let t = self.e2.dot(q) * inv;
        (t > tmin && t < tmax).then_some((t, u, v))
    }

    /// Unit geometric normal (orientation of the vertex normals).
    pub fn geometric_normal(&self) -> Vec3 {
        let g = self.e1.cross(self.e2).norm();
        if g.dot(self.n[0] + self.n[1] + self.n[2]) < 0.0 {
            -g
        } else {
            g
        }
    }

    /// Interpolated shading normal at barycentrics `(u, v)`.
    pub fn shading_normal(&self, u: f64, v: f64) -> Vec3 {
        (self.n[0] * (1.0 - u - v) + self.n[1] * u + self.n[2] * v).norm()
    }
}

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: Vec3,
    hi: Vec3,
    /// Leaf: first triangle; inner: index of the right child (left is `self + 1`).
    index: u32,
    /// Triangles in a leaf, 0 for an inner node.
    count: u32,
}

/// A mesh with its BVH, in the object frame.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// Triangles (reordered by the BVH build).
    pub tris: Vec<Tri>,
    nodes: Vec<Node>,
}

/// A hit on a mesh.
#[derive(Debug, Clone, Copy)]
pub struct MeshHit {
    /// Ray parameter.
    pub t: f64,
    /// Triangle index.
    pub tri: usize,
    /// Barycentric u.
    pub u: f64,
    /// Barycentric v.
    pub v: f64,
}

fn tri_bounds(t: &Tri) -> (Vec3, Vec3) {
    let [a, b, c] = t.vertices();
    (a.min(b).min(c), a.max(b).max(c))
}

impl Mesh {
    /// Builds the BVH over `tris`.
    pub fn new(mut tris: Vec<Tri>) -> Self {
        let mut nodes = Vec::with_capacity(2 * tris.len() / 3 + 1);
        if !tris.is_empty() {
            let n = tris.len();
            build(&mut tris, 0, n, &mut nodes);
        }
        Mesh { tris, nodes }
    }

    /// Axis-aligned bounds of the whole mesh.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.nodes
            .first()
            .map(|n| (n.lo, n.hi))
            .unwrap_or((Vec3::default(), Vec3::default()))
    }

    /// Nearest hit in `(tmin, tmax)`.
    pub fn intersect(&self, ray: &Ray, tmin: f64, tmax: f64) -> Option<MeshHit> {
        let mut best = None;
        self.traverse(ray, tmin, tmax, |tris, tmax| {
            for i in tris {
                if let Some((t, u, v)) = self.tris[i].intersect(ray, tmin, *tmax) {
                    *tmax = t;
                    best = Some(MeshHit { t, tri: i, u, v });
                }
            }
            false
        });
        best
    }

    /// Whether anything is hit in `(tmin, tmax)` (shadow rays).
    pub fn occluded(&self, ray: &Ray, tmin: f64, tmax: f64) -> bool {
        self.traverse(ray, tmin, tmax, |tris, tmax| {
            self.tris[tris]
                .iter()
                .any(|t| t.intersect(ray, tmin, *tmax).is_some())
        })
    }

    /// Depth-first BVH walk: calls `leaf` with the triangle range of every leaf whose box
    /// the ray meets within `[tmin, tmax]`; `leaf` may shrink `tmax` (nearest-hit search) and
    /// returns `true` to stop the walk (any-hit search). Returns whether it was stopped.
    fn traverse(
        &self,
        ray: &Ray,
        tmin: f64,
        mut tmax: f64,
        mut leaf: impl FnMut(std::ops::Range<usize>, &mut f64) -> bool,
    ) -> bool {
        if self.nodes.is_empty() {
            return false;
        }
        let inv = Vec3::new(1.0 / ray.d.x, 1.0 / ray.d.y, 1.0 / ray.d.z);
        let mut stack = [0u32; 64];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let idx = stack[sp];
            let node = &self.nodes[idx as usize];
            if !slab(node, ray, inv, tmin, tmax) {
                continue;
            }
            if node.count > 0 {
                let first = node.index as usize;
                if leaf(first..first + node.count as usize, &mut tmax) {
                    return true;
                }
            } else if sp + 2 <= stack.len() {
                stack[sp] = node.index;
                stack[sp + 1] = idx + 1;
                sp += 2;
            }
        }
        false
    }
}

#[inline]
fn slab(n: &Node, ray: &Ray, inv: Vec3, tmin: f64, tmax: f64) -> bool {
    ray_hits_box(n.lo, n.hi, ray, inv, tmin, tmax)
}

/// Slab test (Kay & Kajiya 1986): does `ray` meet the box `lo..hi` within `[tmin, tmax]`?
/// `inv` is the componentwise inverse of the ray direction.
#[inline]
pub(crate) fn ray_hits_box(lo: Vec3, hi: Vec3, ray: &Ray, inv: Vec3, tmin: f64, tmax: f64) -> bool {
    let mut t0 = tmin;
    let mut t1 = tmax;
    for a in 0..3 {
        let (o, i) = (ray.o.get(a), inv.get(a));
        let mut ta = (lo.get(a) - o) * i;
        let mut tb = (hi.get(a) - o) * i;
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        // NaN (0 · ∞ on a slab face) keeps the interval unchanged.
        if ta > t0 {
            t0 = ta;
        }
        if tb < t1 {
            t1 = tb;
        }
        if t0 > t1 {
            return false;
        }
    }
    true
}

fn build(tris: &mut [Tri], first: usize, end: usize, nodes: &mut Vec<Node>) -> u32 {
    let me = nodes.len();
    let (mut lo, mut hi) = (Vec3::splat(f64::INFINITY), Vec3::splat(f64::NEG_INFINITY));
    let (mut clo, mut chi) = (lo, hi);
    for t in &tris[first..end] {
        let (a, b) = tri_bounds(t);
        lo = lo.min(a);
        hi = hi.max(b);
        let c = (a + b) * 0.5;
        clo = clo.min(c);
        chi = chi.max(c);
    }
    // Pad so that flat leaves (the rim, the floor) have non-degenerate boxes.
    let pad = Vec3::splat(1e-9);
    nodes.push(Node {
        lo: lo - pad,
        hi: hi + pad,
        index: first as u32,
        count: (end - first) as u32,
    });
    if end - first <= 4 {
        return me as u32;
    }
    let ext = chi - clo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = (first + end) / 2;
    tris[first..end].select_nth_unstable_by(mid - first, |a, b| {
        let ca = {
            let (l, h) = tri_bounds(a);
            (l + h).get(axis)
        };
        let cb = {
            let (l, h) = tri_bounds(b);
            (l + h).get(axis)
        };
        ca.total_cmp(&cb)
    });
    build(tris, first, mid, nodes);
    let right = build(tris, mid, end, nodes);
    nodes[me].index = right;
    nodes[me].count = 0;
    me as u32
}

/// The closed surface of a container: outer wall, inner wall, rim, outer base and inner
/// floor, with `segments` points per full turn (rounded to a multiple of 4).
pub fn container_mesh(spec: &ContainerSpec, segments: u32) -> Mesh {
    let k = (segments as usize / 4).max(2);
    let mut tris = Vec::new();
    let wall = |inner: bool, tris: &mut Vec<Tri>| {
        let rings: Vec<Vec<(Vec3, Vec3)>> = spec
            .ring_heights(inner)
            .into_iter()
            .map(|z| {
                let (s, ds) = if inner {
                    spec.inner_at(z)
                } else {
                    spec.outer_at(z)
                };
                outline(spec.round, s, ds, k)
                    .into_iter()
                    .map(|(p, u, dp)| {
                        // Wall normal ⟂ both tangents (see shape::outline): u − (dp·u) ẑ.
                        let n = (u - Vec3::new(0.0, 0.0, dp.x * u.x + dp.y * u.y)).norm();
                        let n = if inner { -n } else { n };
                        (Vec3::new(p.x, p.y, z), n)
                    })
                    .collect()
            })
            .collect();
        let part = if inner {
            Part::InnerWall
        } else {
            Part::OuterWall
        };
        for w in rings.windows(2) {
            quads(&w[0], &w[1], part, tris);
        }
    };
    wall(false, &mut tris);
    wall(true, &mut tris);
    let flat = |z: f64, inner: bool, n: Vec3| -> Vec<(Vec3, Vec3)> {
        let (s, ds) = if inner {
            spec.inner_at(z)
        } else {
            spec.outer_at(z)
        };
        outline(spec.round, s, ds, k)
            .into_iter()
            .map(|(p, _, _)| (Vec3::new(p.x, p.y, z), n))
            .collect()
    };
    let up = Vec3::new(0.0, 0.0, 1.0);
    let h = spec.height;
    quads(
        &flat(h, false, up),
        &flat(h, true, up),
        Part::Rim,
        &mut tris,
    );
    fan(
        Vec3::new(0.0, 0.0, 0.0),
        &flat(0.0, false, -up),
        Part::OuterBase,
        &mut tris,
    );
    fan(
        Vec3::new(0.0, 0.0, spec.base),
        &flat(spec.base, true, up),
        Part::InnerFloor,
        &mut tris,
    );
    Mesh::new(tris)
}

fn quads(a: &[(Vec3, Vec3)], b: &[(Vec3, Vec3)], part: Part, tris: &mut Vec<Tri>) {
    let n = a.len().min(b.len());
    for i in 0..n {
        let j = (i + 1) % n;
        tris.extend(Tri::new(a[i], a[j], b[j], part));
        tris.extend(Tri::new(a[i], b[j], b[i], part));
    }
}

fn fan(c: Vec3, ring: &[(Vec3, Vec3)], part: Part, tris: &mut Vec<Tri>) {
    let n = ring.len();
    let nc = ring.first().map(|r| r.1).unwrap_or_default();
    for i in 0..n {
        tris.extend(Tri::new((c, nc), ring[i], ring[(i + 1) % n], part));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::SceneRng;
    use a4t_core::labels::ObjectKind;

    #[test]
    fn test_bvh_agrees_with_brute_force() {
        let mut rng = SceneRng::new(3, 0);
        for kind in ObjectKind::ALL {
            let spec = ContainerSpec::random(kind, &mut rng, 1.0, 1.5, 1.49, 0.0);
            let mesh = container_mesh(&spec, 48);
            for i in 0..200 {
                let a = i as f64 * 0.37;
                let o = Vec3::new(0.3 * a.cos(), 0.3 * a.sin(), 0.02 + 0.001 * i as f64);
                let target = Vec3::new(0.01 * (a * 3.0).sin(), 0.0, spec.height * 0.5);
                let ray = Ray {
                    o,
                    d: (target - o).norm(),
                };
                let bvh = mesh.intersect(&ray, 1e-9, 10.0).map(|h| h.t);
                let brute = mesh
                    .tris
                    .iter()
                    .filter_map(|t| t.intersect(&ray, 1e-9, 10.0).map(|h| h.0))
                    .fold(None, |m: Option<f64>, t| Some(m.map_or(t, |m| m.min(t))));
                assert_eq!(bvh, brute, "{kind:?} ray {i}");
            }
        }
    }

    #[test]
    fn test_cylinder_wall_is_where_the_radius_says() {
        let mut rng = SceneRng::new(1, 0);
        let spec = ContainerSpec::random(ObjectKind::RoundJar, &mut rng, 1.0, 1.5, 1.49, 0.0);
        let mesh = container_mesh(&spec, 64);
        let r = spec.bottom.hx;
        // A horizontal ray towards the axis from +x at mid height: outer wall at x = r
        // (exactly, since a vertex lies on the x axis).
        let ray = Ray {
            o: Vec3::new(1.0, 0.0, spec.height * 0.5),
            d: Vec3::new(-1.0, 0.0, 0.0),
        };
        let h = mesh.intersect(&ray, 0.0, 10.0).unwrap();
        assert!((1.0 - h.t - r).abs() < 1e-9, "{} vs {r}", 1.0 - h.t);
        assert_eq!(mesh.tris[h.tri].part, Part::OuterWall);
    }
}
