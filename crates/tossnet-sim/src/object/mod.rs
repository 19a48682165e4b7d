//! TEMPORARY STUB (replaced by the real object library).
use nalgebra::{Isometry3, Matrix3, Vector3};
use rapier3d::prelude::{Pose, SharedShape};
use std::path::Path;
#[derive(Debug, Clone, serde::Serialize)]
pub struct MassProperties { pub mass_kg: f64, pub com_in_object_m: Vector3<f64>, pub inertia_com_object_kg_m2: Matrix3<f64>, pub principal_moments_kg_m2: Vector3<f64>, pub principal_axes_in_object: Matrix3<f64> }
#[derive(Debug, Clone, Copy, serde::Serialize, PartialEq)]
pub enum ObjectSet { Seen, Unseen }
#[derive(Debug, Clone, serde::Serialize)]
pub struct Part { pub material: String, pub friction: f64, pub half: Vector3<f64> }
#[derive(Debug, Clone, serde::Serialize)]
pub struct ObjectSpec { pub name: String, pub set: ObjectSet, pub parts: Vec<Part>, pub mass: MassProperties }
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ObjectError(String);
#[derive(Debug, Clone)]
pub struct ObjectLibrary { pub objects: Vec<ObjectSpec> }
impl ObjectLibrary {
    pub fn builtin() -> Self {
        let h = Vector3::new(0.02, 0.03, 0.06);
        let m = 700.0 * 8.0 * h.x * h.y * h.z;
        let i = Vector3::new(m / 3.0 * (h.y * h.y + h.z * h.z), m / 3.0 * (h.x * h.x + h.z * h.z), m / 3.0 * (h.x * h.x + h.y * h.y));
        let mp = MassProperties { mass_kg: m, com_in_object_m: Vector3::zeros(), inertia_com_object_kg_m2: Matrix3::from_diagonal(&i), principal_moments_kg_m2: i, principal_axes_in_object: Matrix3::identity() };
        Self { objects: vec![ObjectSpec { name: "cuboid".into(), set: ObjectSet::Seen, parts: vec![Part { material: "wood".into(), friction: 0.7, half: h }], mass: mp }] }
    }
    pub fn from_file(_p: &Path) -> Result<Self, ObjectError> { Err(ObjectError("stub".into())) }
    pub fn get(&self, name: &str) -> Result<&ObjectSpec, ObjectError> { self.objects.iter().find(|o| o.name == name).ok_or(ObjectError(name.into())) }
    pub fn by_set(&self, set: ObjectSet) -> Vec<&ObjectSpec> { self.objects.iter().filter(|o| o.set == set).collect() }
}
impl ObjectSpec {
    pub fn part_shapes(&self) -> Vec<(Pose, SharedShape, f64)> { self.parts.iter().map(|p| (Pose::IDENTITY, SharedShape::cuboid(p.half.x as f32, p.half.y as f32, p.half.z as f32), p.friction)).collect() }
    pub fn shared_shape(&self) -> SharedShape { SharedShape::compound(self.part_shapes().into_iter().map(|(a, b, _)| (a, b)).collect()) }
    pub fn min_z_world(&self, pose: &Isometry3<f64>) -> f64 {
        let h = self.parts[0].half; let mut m = f64::INFINITY;
        for sx in [-1.0, 1.0] { for sy in [-1.0, 1.0] { for sz in [-1.0, 1.0] { let p = pose * nalgebra::Point3::new(sx * h.x, sy * h.y, sz * h.z); m = m.min(p.z); } } }
        m
    }
    pub fn bounding_radius_m(&self) -> f64 { self.parts[0].half.norm() }
}
