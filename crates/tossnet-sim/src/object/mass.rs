//! Exact mass properties (f64) of the primitive solids and of compounds of them.
//!
//! Every primitive is computed about its own centroid in its own (part) axes from closed-form
//! formulas; convex hulls are integrated exactly over signed tetrahedra. Compounds rotate each
//! part's tensor into the object frame and shift it to the compound centre of mass
//! (parallel-axis theorem).

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};

use super::{MassProperties, Part, Shape};

/// Volume, centroid and inertia per unit density of one solid, in the solid's own frame.
#[derive(Debug, Clone, serde::Serialize)]
pub struct UnitSolid {
    /// Volume in m³.
    pub volume_m3: f64,
    /// Centroid in the part frame (m).
    pub centroid_m: Vector3<f64>,
    /// Inertia tensor about the centroid, part axes, divided by density (m⁵).
    pub inertia_per_density_m5: Matrix3<f64>,
}

/// Volume, centroid and unit-density inertia of `shape` in its part frame.
///
/// Fails only for a hull whose points do not span a volume.
pub fn unit_solid(shape: &Shape) -> Result<UnitSolid, crate::SimError> {
    unit_solid_of(shape).map_err(crate::SimError::Geometry)
}

fn unit_solid_of(shape: &Shape) -> Result<UnitSolid, String> {
    use std::f64::consts::PI;
    let centred = |volume_m3: f64, diag: Vector3<f64>| UnitSolid {
        volume_m3,
        centroid_m: Vector3::zeros(),
        inertia_per_density_m5: Matrix3::from_diagonal(&diag),
    };
    match shape {
        Shape::Box { half_extents_m: h } => {
            let v = 8.0 * h.x * h.y * h.z;
            // Full sizes are 2h, so m(a² + b²)/12 becomes m(hₐ² + h_b²)/3.
            Ok(centred(
                v,
                Vector3::new(
                    v * (h.y * h.y + h.z * h.z) / 3.0,
                    v * (h.x * h.x + h.z * h.z) / 3.0,
                    v * (h.x * h.x + h.y * h.y) / 3.0,
                ),
            ))
        }
        Shape::Sphere { radius_m: r } => {
            let v = 4.0 / 3.0 * PI * r.powi(3);
            let i = 0.4 * v * r * r;
            Ok(centred(v, Vector3::new(i, i, i)))
        }
        Shape::Cylinder {
            radius_m: r,
            half_height_m: hh,
        } => {
            let v = PI * r * r * 2.0 * hh;
            // Length L = 2·hh: transverse m(3r² + L²)/12 = m(r²/4 + hh²/3); axial m r²/2.
            let it = v * (r * r / 4.0 + hh * hh / 3.0);
            Ok(centred(v, Vector3::new(it, it, v * r * r / 2.0)))
        }
        Shape::Capsule {
            radius_m: r,
            half_height_m: hh,
        } => {
            let (r, hh) = (*r, *hh);
            let v_cyl = PI * r * r * 2.0 * hh;
            let v_hemi = 2.0 / 3.0 * PI * r.powi(3);
            // A hemisphere's centroid sits 3r/8 from its flat face. About that centroid its
            // transverse inertia is (2/5 − 9/64)·m r² = 83/320·m r²; the parallel-axis term then
            // moves it to the capsule centre, a distance hh + 3r/8 away.
            let d = hh + 3.0 * r / 8.0;
            let hemi_t = v_hemi * (83.0 / 320.0 * r * r + d * d);
            let it = v_cyl * (r * r / 4.0 + hh * hh / 3.0) + 2.0 * hemi_t;
            let ia = v_cyl * r * r / 2.0 + 2.0 * (0.4 * v_hemi * r * r);
            Ok(centred(v_cyl + 2.0 * v_hemi, Vector3::new(it, it, ia)))
        }
        Shape::Hull { points_m } => hull_unit_solid(points_m),
    }
}

/// Outward-oriented triangles of the convex hull of `points`, as indices into `points`.
///
/// parry's hull (f32) supplies only the topology; every returned vertex is mapped back to the
/// f64 input point it came from, so the integration below stays exact in f64.
pub fn hull_triangles(points: &[Point3<f64>]) -> Result<Vec<[usize; 3]>, crate::SimError> {
    triangles_of(points).map_err(crate::SimError::Geometry)
}

fn triangles_of(points: &[Point3<f64>]) -> Result<Vec<[usize; 3]>, String> {
    use rapier3d::parry::transformation::try_convex_hull;
    if points.len() < 4 {
        return Err(format!(
            "a hull needs at least 4 points, got {}",
            points.len()
        ));
    }
    if let Some(p) = points
        .iter()
        .find(|p| !p.coords.iter().all(|c| c.is_finite()))
    {
        return Err(format!("non-finite point {:?}", p.coords.as_slice()));
    }
    let as_f32: Vec<rapier3d::math::Vector> = points
        .iter()
        .map(|p| rapier3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    let (verts, tris) = try_convex_hull(&as_f32)
        .map_err(|e| format!("points do not span a convex volume ({e})"))?;
    // Map the hull's vertices back to input indices (parry returns copies of input points).
    let mut map = Vec::with_capacity(verts.len());
    for v in &verts {
        let idx = as_f32.iter().position(|q| q == v).ok_or_else(|| {
            "convex hull returned a vertex not among the input points".to_string()
        })?;
        map.push(idx);
    }
    let centre = verts_mean(points, &map);
    let mut out = Vec::with_capacity(tris.len());
    for t in tris {
        let [a, b, c] = [map[t[0] as usize], map[t[1] as usize], map[t[2] as usize]];
        let (pa, pb, pc) = (points[a].coords, points[b].coords, points[c].coords);
        // Orient by the interior point rather than trusting parry's winding convention.
        let n = (pb - pa).cross(&(pc - pa));
        if n.dot(&(pa - centre)) >= 0.0 {
            out.push([a, b, c]);
        } else {
            out.push([a, c, b]);
        }
    }
    Ok(out)
}

fn verts_mean(points: &[Point3<f64>], idx: &[usize]) -> Vector3<f64> {
    let mut s = Vector3::zeros();
    for &i in idx {
        s += points[i].coords;
    }
    s / idx.len().max(1) as f64
}

/// Exact unit-density mass properties of the convex hull of `points` (signed tetrahedra).
fn hull_unit_solid(points: &[Point3<f64>]) -> Result<UnitSolid, String> {
    let tris = triangles_of(points)?;
    // Tetrahedra from an interior reference point keep the terms small and of one sign.
    let mut used: Vec<usize> = tris.iter().flatten().copied().collect();
    used.sort_unstable();
    used.dedup();
    let o = verts_mean(points, &used);
    let mut volume = 0.0;
    let mut first = Vector3::zeros();
    let mut second = Matrix3::zeros(); // ∫ x xᵀ dV, x relative to o
    for [a, b, c] in &tris {
        let (p1, p2, p3) = (
            points[*a].coords - o,
            points[*b].coords - o,
            points[*c].coords - o,
        );
        let v = p1.dot(&p2.cross(&p3)) / 6.0;
        let s = p1 + p2 + p3; // the 4th vertex is the origin o
        volume += v;
        first += v * s / 4.0;
        // ∫_tet x xᵀ dV = V/20 · (Σ pᵢpᵢᵀ + s sᵀ) for a tetrahedron with a vertex at the origin.
        second += v / 20.0
            * (p1 * p1.transpose() + p2 * p2.transpose() + p3 * p3.transpose() + s * s.transpose());
    }
    let extent = used
        .iter()
        .map(|&i| (points[i].coords - o).norm())
        .fold(0.0, f64::max);
    // Coplanar or collinear points give a (near-)zero volume even when parry returns a mesh.
    if volume.is_nan() || volume <= 1e-6 * extent.powi(3) {
        return Err(format!(
            "points are coplanar or degenerate (hull volume {volume:.3e} m³)"
        ));
    }
    let c = first / volume;
    let second_c = second - volume * c * c.transpose();
    let inertia = Matrix3::identity() * second_c.trace() - second_c;
    Ok(UnitSolid {
        volume_m3: volume,
        centroid_m: o + c,
        inertia_per_density_m5: inertia,
    })
}

impl MassProperties {
    /// Builds the full record (principal moments ascending, right-handed axes) from a mass, CoM
    /// and inertia tensor about the CoM in object axes.
    pub fn from_mass_com_inertia(
        mass_kg: f64,
        com_in_object_m: Vector3<f64>,
        inertia_com_object_kg_m2: Matrix3<f64>,
    ) -> Self {
        // Symmetrise: summing rotated tensors leaves round-off asymmetry of order 1e-17.
        let sym = (inertia_com_object_kg_m2 + inertia_com_object_kg_m2.transpose()) * 0.5;
        let eig = SymmetricEigen::new(sym);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let moments = Vector3::new(
            eig.eigenvalues[order[0]],
            eig.eigenvalues[order[1]],
            eig.eigenvalues[order[2]],
        );
        let mut axes = Matrix3::from_columns(&[
            eig.eigenvectors.column(order[0]).into_owned(),
            eig.eigenvectors.column(order[1]).into_owned(),
            eig.eigenvectors.column(order[2]).into_owned(),
        ]);
        if axes.determinant() < 0.0 {
            axes.set_column(2, &(-axes.column(2)));
        }
        MassProperties {
            mass_kg,
            com_in_object_m,
            inertia_com_object_kg_m2: sym,
            principal_moments_kg_m2: moments,
            principal_axes_in_object: axes,
        }
    }
}

/// Mass properties of a union of non-overlapping parts, in the object frame.
pub fn compound_mass_properties(parts: &[Part]) -> Result<MassProperties, crate::SimError> {
    compound_of(parts).map_err(crate::SimError::Geometry)
}

fn compound_of(parts: &[Part]) -> Result<MassProperties, String> {
    let mut solids = Vec::with_capacity(parts.len());
    let mut mass = 0.0;
    let mut moment = Vector3::zeros();
    for (i, part) in parts.iter().enumerate() {
        let s = unit_solid_of(&part.shape).map_err(|e| format!("part {i}: {e}"))?;
        let m = s.volume_m3 * part.density_kg_m3;
        let c = part.pose_in_object * Point3::from(s.centroid_m);
        mass += m;
        moment += m * c.coords;
        solids.push((s, m, c.coords));
    }
    if mass.is_nan() || mass <= 0.0 {
        return Err("total mass is zero".to_string());
    }
    let com = moment / mass;
    let mut inertia = Matrix3::zeros();
    for ((s, m, c), part) in solids.iter().zip(parts) {
        let r = part.pose_in_object.rotation.to_rotation_matrix();
        let r = r.matrix();
        let d = c - com;
        inertia += r * (s.inertia_per_density_m5 * part.density_kg_m3) * r.transpose()
            + *m * (Matrix3::identity() * d.norm_squared() - d * d.transpose());
    }
    Ok(MassProperties::from_mass_com_inertia(mass, com, inertia))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use std::f64::consts::PI;

    fn part(shape: Shape, density: f64, pose: Isometry3<f64>) -> Part {
        Part {
            shape,
            pose_in_object: pose,
            material: "custom".into(),
            density_kg_m3: density,
            friction: 0.5,
        }
    }

    fn single(shape: Shape, density: f64) -> MassProperties {
        compound_mass_properties(&[part(shape, density, Isometry3::identity())]).unwrap()
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-300)
    }

    fn assert_diag(m: &MassProperties, expect: [f64; 3], tol: f64) {
        let i = &m.inertia_com_object_kg_m2;
        for k in 0..3 {
            assert!(
                rel(i[(k, k)], expect[k]) < tol,
                "I[{k}{k}] = {} vs {}",
                i[(k, k)],
                expect[k]
            );
        }
        let scale = expect.iter().cloned().fold(0.0, f64::max);
        for r in 0..3 {
            for c in 0..3 {
                if r != c {
                    assert!(
                        i[(r, c)].abs() < tol * scale,
                        "off-diagonal {r}{c} = {}",
                        i[(r, c)]
                    );
                }
            }
        }
    }

    fn box_shape(a: f64, b: f64, c: f64) -> Shape {
        Shape::Box {
            half_extents_m: Vector3::new(a, b, c),
        }
    }

    #[test]
    fn box_matches_textbook() {
        // 40 x 60 x 120 mm block of density 700.
        let (x, y, z, rho) = (0.04, 0.06, 0.12, 700.0);
        let m = single(box_shape(x / 2.0, y / 2.0, z / 2.0), rho);
        let mass = rho * x * y * z;
        assert!(rel(m.mass_kg, mass) < 1e-12);
        assert!(m.com_in_object_m.norm() < 1e-15);
        assert_diag(
            &m,
            [
                mass / 12.0 * (y * y + z * z),
                mass / 12.0 * (x * x + z * z),
                mass / 12.0 * (x * x + y * y),
            ],
            1e-12,
        );
    }

    #[test]
    fn sphere_matches_textbook() {
        let (r, rho) = (0.035, 1150.0);
        let m = single(Shape::Sphere { radius_m: r }, rho);
        let mass = rho * 4.0 * PI * r * r * r / 3.0;
        assert!(rel(m.mass_kg, mass) < 1e-12);
        let i = 2.0 / 5.0 * mass * r * r;
        assert_diag(&m, [i, i, i], 1e-12);
    }

    #[test]
    fn cylinder_matches_textbook() {
        let (r, len, rho) = (0.02, 0.08, 2700.0);
        let m = single(
            Shape::Cylinder {
                radius_m: r,
                half_height_m: len / 2.0,
            },
            rho,
        );
        let mass = rho * PI * r * r * len;
        assert!(rel(m.mass_kg, mass) < 1e-12);
        let it = mass * (3.0 * r * r + len * len) / 12.0;
        assert_diag(&m, [it, it, mass * r * r / 2.0], 1e-12);
    }

    #[test]
    fn capsule_matches_textbook_and_slice_integral() {
        let (r, h, rho) = (0.02, 0.04, 1050.0);
        let m = single(
            Shape::Capsule {
                radius_m: r,
                half_height_m: h,
            },
            rho,
        );
        // Textbook: cylinder mass m_c plus a full sphere's mass m_s split into two caps.
        let m_c = rho * PI * r * r * 2.0 * h;
        let m_s = rho * 4.0 / 3.0 * PI * r * r * r;
        assert!(rel(m.mass_kg, m_c + m_s) < 1e-12);
        let i_axial = m_c * r * r / 2.0 + m_s * 2.0 * r * r / 5.0;
        let i_trans = m_c * (r * r / 4.0 + h * h / 3.0)
            + m_s * (2.0 * r * r / 5.0 + h * h + 3.0 * h * r / 4.0);
        assert_diag(&m, [i_trans, i_trans, i_axial], 1e-12);

        // Independent check: integrate thin discs along the axis (Simpson's rule).
        let n = 20000;
        let (z0, z1) = (-(h + r), h + r);
        let dz = (z1 - z0) / n as f64;
        let (mut mass_i, mut ixx_i) = (0.0, 0.0);
        for k in 0..=n {
            let z: f64 = z0 + k as f64 * dz;
            let rad2 = if z.abs() <= h {
                r * r
            } else {
                (r * r - (z.abs() - h).powi(2)).max(0.0)
            };
            let wgt = if k == 0 || k == n {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let dm = rho * PI * rad2;
            mass_i += wgt * dm;
            ixx_i += wgt * dm * (rad2 / 4.0 + z * z);
        }
        mass_i *= dz / 3.0;
        ixx_i *= dz / 3.0;
        assert!(rel(m.mass_kg, mass_i) < 1e-7, "{} vs {}", m.mass_kg, mass_i);
        assert!(rel(m.inertia_com_object_kg_m2[(0, 0)], ixx_i) < 1e-7);
    }

    #[test]
    fn hull_of_box_corners_equals_box() {
        let (a, b, c, rho) = (0.03, 0.02, 0.06, 650.0);
        let mut pts = Vec::new();
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    // Offset the box so the reference point is not trivially the origin.
                    pts.push(Point3::new(0.01 + sx * a, -0.02 + sy * b, 0.005 + sz * c));
                }
            }
        }
        let h = single(Shape::Hull { points_m: pts }, rho);
        let bx = single(box_shape(a, b, c), rho);
        assert!(rel(h.mass_kg, bx.mass_kg) < 1e-9);
        assert!((h.com_in_object_m - Vector3::new(0.01, -0.02, 0.005)).norm() < 1e-12);
        for r in 0..3 {
            for k in 0..3 {
                let scale =
                    bx.inertia_com_object_kg_m2[(2, 2)].max(bx.inertia_com_object_kg_m2[(0, 0)]);
                let d = (h.inertia_com_object_kg_m2[(r, k)] - bx.inertia_com_object_kg_m2[(r, k)])
                    .abs();
                assert!(d < 1e-9 * scale, "I[{r}{k}] differs by {d}");
            }
        }
    }

    #[test]
    fn hull_of_regular_tetrahedron_matches_closed_form() {
        let s = 0.025;
        let pts = vec![
            Point3::new(s, s, s),
            Point3::new(s, -s, -s),
            Point3::new(-s, s, -s),
            Point3::new(-s, -s, s),
        ];
        let rho = 2700.0;
        let m = single(Shape::Hull { points_m: pts }, rho);
        let edge = 2.0 * s * 2f64.sqrt();
        let mass = rho * edge.powi(3) / (6.0 * 2f64.sqrt());
        assert!(rel(m.mass_kg, mass) < 1e-12);
        // A regular tetrahedron's inertia about its centroid is isotropic: m a² / 20.
        let i = mass * edge * edge / 20.0;
        assert_diag(&m, [i, i, i], 1e-12);
    }

    #[test]
    fn hull_rejects_coplanar_and_too_few_points() {
        let flat: Vec<_> = (0..6)
            .map(|k| {
                let t = k as f64;
                Point3::new(t.cos() * 0.02, t.sin() * 0.02, 0.01)
            })
            .collect();
        assert!(unit_solid(&Shape::Hull { points_m: flat }).is_err());
        let three = vec![
            Point3::origin(),
            Point3::new(0.01, 0.0, 0.0),
            Point3::new(0.0, 0.01, 0.0),
        ];
        assert!(unit_solid(&Shape::Hull { points_m: three }).is_err());
    }

    #[test]
    fn two_boxes_side_by_side_equal_one_long_box() {
        let rho = 500.0;
        let half = Vector3::new(0.02, 0.015, 0.03);
        let left = part(
            box_shape(half.x, half.y, half.z),
            rho,
            Translation3::new(-0.02, 0.0, 0.0).into(),
        );
        let right = part(
            box_shape(half.x, half.y, half.z),
            rho,
            Translation3::new(0.02, 0.0, 0.0).into(),
        );
        let pair = compound_mass_properties(&[left, right]).unwrap();
        let long = single(box_shape(2.0 * half.x, half.y, half.z), rho);
        assert!(rel(pair.mass_kg, long.mass_kg) < 1e-12);
        assert!(pair.com_in_object_m.norm() < 1e-15);
        assert!(
            (pair.inertia_com_object_kg_m2 - long.inertia_com_object_kg_m2).norm()
                < 1e-12 * long.inertia_com_object_kg_m2.norm()
        );
    }

    #[test]
    fn offset_sphere_keeps_inertia_about_its_com() {
        let off = Vector3::new(0.1, -0.05, 0.2);
        let s = Shape::Sphere { radius_m: 0.03 };
        let moved =
            compound_mass_properties(&[part(s.clone(), 1000.0, Translation3::from(off).into())])
                .unwrap();
        let centred = single(s, 1000.0);
        assert!((moved.com_in_object_m - off).norm() < 1e-15);
        assert!((moved.inertia_com_object_kg_m2 - centred.inertia_com_object_kg_m2).norm() < 1e-15);
    }

    #[test]
    fn box_rotated_about_z_swaps_ixx_iyy() {
        let b = box_shape(0.01, 0.03, 0.05);
        let straight = single(b.clone(), 800.0);
        let rot = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI / 2.0),
        );
        let turned = compound_mass_properties(&[part(b, 800.0, rot)]).unwrap();
        let (s, t) = (
            &straight.inertia_com_object_kg_m2,
            &turned.inertia_com_object_kg_m2,
        );
        assert!(rel(t[(0, 0)], s[(1, 1)]) < 1e-12);
        assert!(rel(t[(1, 1)], s[(0, 0)]) < 1e-12);
        assert!(rel(t[(2, 2)], s[(2, 2)]) < 1e-12);
        assert!(t[(0, 1)].abs() < 1e-12 * s[(2, 2)]);
    }

    #[test]
    fn principal_moments_of_rotated_box_are_the_box_moments() {
        let b = box_shape(0.01, 0.03, 0.05);
        let straight = single(b.clone(), 800.0);
        let rot = Isometry3::from_parts(
            Translation3::new(0.01, 0.02, -0.03),
            UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1),
        );
        let turned = compound_mass_properties(&[part(b, 800.0, rot)]).unwrap();
        let d = straight.inertia_com_object_kg_m2.diagonal();
        let mut expect = [d.x, d.y, d.z];
        expect.sort_by(f64::total_cmp);
        for (k, e) in expect.iter().enumerate() {
            assert!(rel(turned.principal_moments_kg_m2[k], *e) < 1e-10);
        }
        let axes = turned.principal_axes_in_object;
        assert!((axes.transpose() * axes - Matrix3::identity()).norm() < 1e-10);
        assert!(
            (axes.determinant() - 1.0).abs() < 1e-10,
            "axes must be right-handed"
        );
        // The columns really diagonalise the tensor.
        let diag = axes.transpose() * turned.inertia_com_object_kg_m2 * axes;
        for k in 0..3 {
            assert!(rel(diag[(k, k)], expect[k]) < 1e-10);
        }
        // The smallest moment of a box is about its longest (here: part z) axis.
        let long_axis = rot.rotation * Vector3::z();
        assert!(axes.column(0).dot(&long_axis).abs() > 1.0 - 1e-9);
    }
}
