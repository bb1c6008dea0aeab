//! Plane geometry of the load's outline: area, centroid and second moment of a simple
//! polygon (shoelace formulas), point containment with a tolerance, simplicity checks.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// An outline in the load frame, m.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ShapeSpec {
    /// A simple polygon, vertices in order (either winding), m.
    Polygon(Vec<(f64, f64)>),
    /// A rectangle centred on the origin: full width along x and height along y, m.
    Box(f64, f64),
    /// A disc centred on the origin: radius, m.
    Circle(f64),
}

/// Sides given to a circle when it has to be drawn or collided as a polygon.
const CIRCLE_SIDES: usize = 64;

/// A closed polygon, vertices in order, in the load frame, m.
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    /// Vertices, m.
    pub vertices: Vec<[f64; 2]>,
}

/// Mass properties of a uniform plate of a shape, per unit mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeProperties {
    /// Area, m².
    pub area: f64,
    /// Centroid in the load frame, m.
    pub centroid: [f64; 2],
    /// Polar moment of inertia about the centroid divided by the mass, m² (kg m² per kg).
    pub polar_moment_about_centroid_per_kg: f64,
}

impl ShapeProperties {
    /// Exact properties of the shape (a circle is treated as a disc, not as its polygon).
    pub fn of(shape: &ShapeSpec) -> ShapeProperties {
        match *shape {
            ShapeSpec::Circle(r) => ShapeProperties {
                area: PI * r * r,
                centroid: [0.0, 0.0],
                polar_moment_about_centroid_per_kg: 0.5 * r * r,
            },
            ShapeSpec::Box(w, h) => ShapeProperties {
                area: w * h,
                centroid: [0.0, 0.0],
                polar_moment_about_centroid_per_kg: (w * w + h * h) / 12.0,
            },
            ShapeSpec::Polygon(_) => Polygon::from_shape(shape).properties(),
        }
    }
}

impl Polygon {
    /// The outline of a shape spec.
    pub fn from_shape(shape: &ShapeSpec) -> Polygon {
        let vertices = match shape {
            ShapeSpec::Polygon(v) => v.iter().map(|&(x, y)| [x, y]).collect(),
            &ShapeSpec::Box(w, h) => {
                let (a, b) = (0.5 * w, 0.5 * h);
                vec![[-a, -b], [a, -b], [a, b], [-a, b]]
            }
            &ShapeSpec::Circle(r) => (0..CIRCLE_SIDES)
                .map(|k| {
                    let a = 2.0 * PI * k as f64 / CIRCLE_SIDES as f64;
                    [r * a.cos(), r * a.sin()]
                })
                .collect(),
        };
        Polygon { vertices }
    }

    /// Edges as pairs of consecutive vertices, the last closing the outline.
    pub fn edges(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
        let n = self.vertices.len();
        (0..n).map(move |i| (self.vertices[i], self.vertices[(i + 1) % n]))
    }

    /// Signed area (positive when counter-clockwise), m².
    pub fn signed_area(&self) -> f64 {
        0.5 * self.edges().map(|(a, b)| cross(a, b)).sum::<f64>()
    }

    /// Area, centroid and polar moment about the centroid per kg of a uniform plate.
    pub fn properties(&self) -> ShapeProperties {
        let (mut a2, mut cx, mut cy, mut j) = (0.0, 0.0, 0.0, 0.0);
        for (p, q) in self.edges() {
            let c = cross(p, q);
            a2 += c;
            cx += (p[0] + q[0]) * c;
            cy += (p[1] + q[1]) * c;
            // Polar second moment about the origin of the triangle (0, p, q), times 12.
            j += c * (p[0] * p[0] + p[0] * q[0] + q[0] * q[0] + p[1] * p[1] + p[1] * q[1] + q[1] * q[1]);
        }
        let area = 0.5 * a2;
        let centroid = [cx / (3.0 * a2), cy / (3.0 * a2)];
        let j_origin = j / 12.0; // signed like the area
        let per_kg_origin = j_origin / area;
        let c2 = centroid[0] * centroid[0] + centroid[1] * centroid[1];
        ShapeProperties { area: area.abs(), centroid, polar_moment_about_centroid_per_kg: per_kg_origin - c2 }
    }

    /// Whether any two non-adjacent edges cross or touch (the polygon is not simple).
    pub fn self_intersects(&self) -> bool {
        let n = self.vertices.len();
        let e: Vec<_> = self.edges().collect();
        for i in 0..n {
            for j in i + 1..n {
                let adjacent = j == i + 1 || (i == 0 && j == n - 1);
                if !adjacent && segments_intersect(e[i].0, e[i].1, e[j].0, e[j].1) {
                    return true;
                }
            }
        }
        false
    }

    /// Whether the polygon is convex (no reflex vertex).
    pub fn is_convex(&self) -> bool {
        let n = self.vertices.len();
        let mut sign = 0.0f64;
        for i in 0..n {
            let a = self.vertices[i];
            let b = self.vertices[(i + 1) % n];
            let c = self.vertices[(i + 2) % n];
            let z = cross([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]);
            if z.abs() > 1e-12 {
                if sign != 0.0 && z.signum() != sign {
                    return false;
                }
                sign = z.signum();
            }
        }
        true
    }

    /// Distance from a point to the outline, m.
    pub fn distance_to_boundary(&self, p: [f64; 2]) -> f64 {
        self.edges().map(|(a, b)| point_segment_distance(p, a, b)).fold(f64::INFINITY, f64::min)
    }

    /// Whether a point lies inside the outline (even-odd rule; the boundary is inside up
    /// to `tolerance`, m).
    pub fn contains(&self, p: [f64; 2], tolerance: f64) -> bool {
        if self.distance_to_boundary(p) <= tolerance {
            return true;
        }
        let mut inside = false;
        for (a, b) in self.edges() {
            if (a[1] > p[1]) != (b[1] > p[1]) {
                let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                if p[0] < x {
                    inside = !inside;
                }
            }
        }
        inside
    }
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let ap = [p[0] - a[0], p[1] - a[1]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if len2 > 0.0 { ((ap[0] * ab[0] + ap[1] * ab[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let d = [ap[0] - t * ab[0], ap[1] - t * ab[1]];
    (d[0] * d[0] + d[1] * d[1]).sqrt()
}

fn segments_intersect(p1: [f64; 2], p2: [f64; 2], q1: [f64; 2], q2: [f64; 2]) -> bool {
    let d = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| cross([b[0] - a[0], b[1] - a[1]], [c[0] - a[0], c[1] - a[1]]);
    let on = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        c[0] >= a[0].min(b[0]) && c[0] <= a[0].max(b[0]) && c[1] >= a[1].min(b[1]) && c[1] <= a[1].max(b[1])
    };
    let (d1, d2, d3, d4) = (d(q1, q2, p1), d(q1, q2, p2), d(p1, p2, q1), d(p1, p2, q2));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return true;
    }
    (d1 == 0.0 && on(q1, q2, p1))
        || (d2 == 0.0 && on(q1, q2, p2))
        || (d3 == 0.0 && on(p1, p2, q1))
        || (d4 == 0.0 && on(p1, p2, q2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_polygon_matches_closed_form() {
        let spec = ShapeSpec::Box(2.0, 0.5);
        let exact = ShapeProperties::of(&spec);
        let poly = Polygon::from_shape(&spec).properties();
        assert!((poly.area - exact.area).abs() < 1e-12);
        assert!(poly.centroid[0].abs() < 1e-12 && poly.centroid[1].abs() < 1e-12);
        let rel = (poly.polar_moment_about_centroid_per_kg - exact.polar_moment_about_centroid_per_kg).abs()
            / exact.polar_moment_about_centroid_per_kg;
        assert!(rel < 1e-12, "relative error {rel}");
    }

    #[test]
    fn offset_triangle_centroid_and_parallel_axis() {
        // Right triangle (0,0),(3,0),(0,3) shifted by (1,2): centroid (2,3), J_c/m = (a²+b²)/18.
        let p = Polygon { vertices: vec![[1.0, 2.0], [4.0, 2.0], [1.0, 5.0]] };
        let s = p.properties();
        assert!((s.centroid[0] - 2.0).abs() < 1e-12 && (s.centroid[1] - 3.0).abs() < 1e-12);
        assert!((s.polar_moment_about_centroid_per_kg - 18.0 / 18.0).abs() < 1e-12);
        assert!((s.area - 4.5).abs() < 1e-12);
    }

    #[test]
    fn containment_with_tolerance() {
        let p = Polygon::from_shape(&ShapeSpec::Box(1.0, 1.0));
        assert!(p.contains([0.0, 0.0], 0.0));
        assert!(p.contains([0.5, 0.2], 1e-3)); // on the edge
        assert!(p.contains([0.5009, 0.2], 1e-3));
        assert!(!p.contains([0.502, 0.2], 1e-3));
    }

    #[test]
    fn bow_tie_is_not_simple() {
        let p = Polygon { vertices: vec![[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]] };
        assert!(p.self_intersects());
        assert!(!Polygon::from_shape(&ShapeSpec::Box(1.0, 2.0)).self_intersects());
    }
}
