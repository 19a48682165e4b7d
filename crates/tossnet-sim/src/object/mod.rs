//! Object library: the rigid objects the simulated UR5 + Robotiq 2F-85 tosses.
//!
//! Objects are unions of non-overlapping solid primitives (box, sphere, cylinder, capsule,
//! convex hull), each with its own material, described in TOML (format: `docs/objects.md`).
//! Loading validates everything once and computes exact f64 mass properties, so the simulator
//! and the dataset writer can rely on an [`ObjectSpec`] being physically sensible.
//! The built-in library (`library.toml`, 20 seen + 11 unseen objects) mirrors the variety of
//! TossNet's object datasets (paper Sec. IV-A: cylinders, cubes, polyhedra, non-homogeneous
//! objects; rubber, aluminium, wood, ABS).

mod mass;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::OnceLock;

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::SharedShape;
use serde::{Deserialize, Serialize};

pub use mass::{compound_mass_properties, hull_triangles, unit_solid, UnitSolid};

/// The built-in library text, embedded at compile time.
const BUILTIN_TOML: &str = include_str!("library.toml");
/// Label used in error messages about the built-in library.
pub const BUILTIN_LABEL: &str = "built-in object library.toml";
/// Lightest accepted object (kg); below it the F/T signal would be pure noise.
pub const MIN_MASS_KG: f64 = 0.001;
/// Heaviest accepted object (kg): the UR5 payload (hardware.md).
pub const MAX_MASS_KG: f64 = 5.0;
/// Widest accepted grasp width (m): 2F-85 stroke of 85 mm less a margin for the pads to close.
pub const MAX_GRASP_WIDTH_M: f64 = 0.080;
/// Penetration between two parts tolerated as "touching" (m); more is an overlap error.
pub const OVERLAP_TOLERANCE_M: f64 = 1e-4;

crate::named! {
    /// Whether an object belongs to the training ("seen") or evaluation-only ("unseen") set.
    #[derive(PartialOrd, Ord)]
    pub enum ObjectSet as "object set" {
        /// Objects whose tosses may be used for training (paper: O_s, O_r).
        Seen = "seen",
        /// Objects kept out of training, for independent evaluation (paper: unseen set).
        Unseen = "unseen",
    }
}

/// A named material: density and Coulomb friction against the gripper's rubber pads.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Material {
    /// Density in kg/m³ (effective density for printed parts).
    pub density_kg_m3: f64,
    /// Coulomb friction coefficient μ against the 2F-85's rubber finger pads.
    pub friction: f64,
}

/// A solid primitive in its part frame (cylinder and capsule axes along the part's local z).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "shape", rename_all = "lowercase")]
pub enum Shape {
    /// Rectangular box centred on the part origin.
    Box {
        /// Half sizes along the part's x, y, z (m).
        half_extents_m: Vector3<f64>,
    },
    /// Solid sphere centred on the part origin.
    Sphere {
        /// Radius (m).
        radius_m: f64,
    },
    /// Solid cylinder centred on the part origin, axis along local z.
    Cylinder {
        /// Radius (m).
        radius_m: f64,
        /// Half the length along the axis (m).
        half_height_m: f64,
    },
    /// Solid capsule (cylinder with hemispherical caps) centred on the origin, axis local z.
    Capsule {
        /// Radius of the cylinder and of the caps (m).
        radius_m: f64,
        /// Half the length of the cylindrical section only (m).
        half_height_m: f64,
    },
    /// Convex hull of a point set in the part frame.
    Hull {
        /// The points (m); at least 4, not coplanar.
        points_m: Vec<Point3<f64>>,
    },
}

impl Shape {
    /// The shape's keyword in the file format.
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Box { .. } => "box",
            Shape::Sphere { .. } => "sphere",
            Shape::Cylinder { .. } => "cylinder",
            Shape::Capsule { .. } => "capsule",
            Shape::Hull { .. } => "hull",
        }
    }
}

/// One solid part of an object: shape, placement in the object frame and resolved material.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Part {
    /// The primitive, in the part frame.
    pub shape: Shape,
    /// Part frame expressed in the object frame.
    pub pose_in_object: Isometry3<f64>,
    /// Material name, or "custom" when the part gave its own density.
    pub material: String,
    /// Density used for this part (kg/m³).
    pub density_kg_m3: f64,
    /// Friction coefficient against the gripper pads used for this part.
    pub friction: f64,
}

/// Exact mass properties of an object, in the object frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MassProperties {
    /// Total mass (kg).
    pub mass_kg: f64,
    /// Centre of mass in the object frame (m).
    pub com_in_object_m: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in object axes (kg·m²).
    pub inertia_com_object_kg_m2: Matrix3<f64>,
    /// Principal moments of inertia, ascending (kg·m²).
    pub principal_moments_kg_m2: Vector3<f64>,
    /// Principal axes as columns (object frame), same order as the moments, right-handed.
    pub principal_axes_in_object: Matrix3<f64>,
}

/// A validated object: its parts and their exact mass properties.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectSpec {
    /// Unique name (ASCII letters, digits, `_`, `-`).
    pub name: String,
    /// Seen (training) or unseen (evaluation-only) set.
    pub set: ObjectSet,
    /// Free-text description.
    pub description: String,
    /// The non-overlapping solid parts, in the object frame.
    pub parts: Vec<Part>,
    /// Mass properties of the union of the parts.
    pub mass: MassProperties,
    /// True when every part has the same density (uniform mass distribution).
    pub homogeneous: bool,
}

/// A set of named materials and validated objects.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectLibrary {
    /// Materials by name (for a user file: built-in ones merged with the file's, file wins).
    pub materials: BTreeMap<String, Material>,
    /// Objects in file order.
    pub objects: Vec<ObjectSpec>,
}

/// Why a library could not be loaded or an object not found; always one line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObjectError {
    /// The file could not be read.
    #[error("{label}: cannot read the file: {message}")]
    Io {
        /// File label (path).
        label: String,
        /// OS error text.
        message: String,
    },
    /// The text is not valid TOML.
    #[error("{label}:{line}:{column}: TOML syntax error: {message}")]
    Syntax {
        /// File label.
        label: String,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// Parser message.
        message: String,
    },
    /// A field is missing, unknown, malformed, out of range or inconsistent.
    #[error("{label}: {location}: field `{field}`: {message}")]
    Invalid {
        /// File label.
        label: String,
        /// Where: "top level", "material `x`", "object `x`" or "object `x` part N".
        location: String,
        /// The offending key (for whole-object checks: `parts`).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// [`ObjectLibrary::get`] was asked for a name the library does not hold.
    #[error("unknown object `{name}`; available: {available}")]
    UnknownObject {
        /// The requested name.
        name: String,
        /// Comma-separated names in the library.
        available: String,
    },
}

// ------------------------------------------------------------------------------------------
// Raw (file) representation. Each level is deserialised separately from a `toml::Value` so an
// error can name the object and part it belongs to.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    #[serde(default)]
    materials: BTreeMap<String, toml::Value>,
    #[serde(default)]
    objects: Vec<toml::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMaterial {
    density_kg_m3: f64,
    friction: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObject {
    name: String,
    set: String,
    #[serde(default)]
    description: String,
    parts: Vec<toml::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPart {
    shape: String,
    half_extents_m: Option<[f64; 3]>,
    radius_m: Option<f64>,
    half_height_m: Option<f64>,
    points_m: Option<Vec<[f64; 3]>>,
    position_m: Option<[f64; 3]>,
    rotation_rpy_rad: Option<[f64; 3]>,
    material: Option<String>,
    density_kg_m3: Option<f64>,
    friction: Option<f64>,
}

/// Error context while loading: file label and location inside it.
struct Ctx<'a> {
    label: &'a str,
    location: String,
}

impl Ctx<'_> {
    fn err(&self, field: &str, message: impl Into<String>) -> ObjectError {
        ObjectError::Invalid {
            label: self.label.to_string(),
            location: self.location.clone(),
            field: field.to_string(),
            message: message.into(),
        }
    }

    /// Deserialises `value`, turning serde's multi-line message into a one-line error whose
    /// field is the key serde names (unknown/missing field, or the path of a bad value).
    fn de<T: for<'de> Deserialize<'de>>(&self, value: toml::Value) -> Result<T, ObjectError> {
        value.try_into().map_err(|e: toml::de::Error| {
            let text = e.to_string();
            let lines: Vec<&str> = text
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect();
            // toml appends the key path of a bad value as a line "in `a.b`".
            let path = lines
                .iter()
                .find_map(|l| l.strip_prefix("in `").and_then(|r| r.strip_suffix('`')));
            let message = lines
                .iter()
                .filter(|l| !l.starts_with("in `"))
                .copied()
                .collect::<Vec<_>>()
                .join("; ");
            let field = path
                .or_else(|| backticked_after(&message, "unknown field `"))
                .or_else(|| backticked_after(&message, "missing field `"))
                .unwrap_or("?")
                .to_string();
            self.err(&field, message)
        })
    }
}

fn backticked_after<'a>(text: &'a str, prefix: &str) -> Option<&'a str> {
    let start = text.find(prefix)? + prefix.len();
    let len = text[start..].find('`')?;
    Some(&text[start..start + len])
}

fn positive(ctx: &Ctx, field: &str, v: f64) -> Result<f64, ObjectError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ctx.err(field, format!("must be finite and > 0, got {v}")))
    }
}

fn finite3(ctx: &Ctx, field: &str, v: [f64; 3]) -> Result<Vector3<f64>, ObjectError> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(Vector3::from(v))
    } else {
        Err(ctx.err(field, format!("must be finite, got {v:?}")))
    }
}

fn friction_ok(ctx: &Ctx, field: &str, v: f64) -> Result<f64, ObjectError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ctx.err(field, format!("must be finite and >= 0, got {v}")))
    }
}

fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// R = Rz(yaw)·Ry(pitch)·Rx(roll) — nalgebra's `from_euler_angles` convention.
fn rpy_rotation(rpy: Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(rpy.x, rpy.y, rpy.z)
}

fn parse_material(ctx: &Ctx, value: toml::Value) -> Result<Material, ObjectError> {
    let raw: RawMaterial = ctx.de(value)?;
    Ok(Material {
        density_kg_m3: positive(ctx, "density_kg_m3", raw.density_kg_m3)?,
        friction: friction_ok(ctx, "friction", raw.friction)?,
    })
}

fn parse_part(
    ctx: &Ctx,
    value: toml::Value,
    materials: &BTreeMap<String, Material>,
) -> Result<Part, ObjectError> {
    let raw: RawPart = ctx.de(value)?;
    // Each shape names the keys it uses; any other size key is a mistake worth reporting.
    let given: [(&str, bool); 4] = [
        ("half_extents_m", raw.half_extents_m.is_some()),
        ("radius_m", raw.radius_m.is_some()),
        ("half_height_m", raw.half_height_m.is_some()),
        ("points_m", raw.points_m.is_some()),
    ];
    let wants: &[&str] = match raw.shape.as_str() {
        "box" => &["half_extents_m"],
        "sphere" => &["radius_m"],
        "cylinder" | "capsule" => &["radius_m", "half_height_m"],
        "hull" => &["points_m"],
        other => {
            return Err(ctx.err(
                "shape",
                format!(
                    "unknown shape `{other}` (expected box, cylinder, sphere, capsule or hull)"
                ),
            ))
        }
    };
    for (key, present) in given {
        if present && !wants.contains(&key) {
            return Err(ctx.err(key, format!("not used by shape `{}`", raw.shape)));
        }
        if !present && wants.contains(&key) {
            return Err(ctx.err(key, format!("required by shape `{}`", raw.shape)));
        }
    }
    let shape = match raw.shape.as_str() {
        "box" => {
            let h = raw.half_extents_m.unwrap_or_default();
            for (k, v) in h.iter().enumerate() {
                positive(ctx, "half_extents_m", *v).map_err(|_| {
                    ctx.err(
                        "half_extents_m",
                        format!("component {k} must be finite and > 0, got {v}"),
                    )
                })?;
            }
            Shape::Box {
                half_extents_m: Vector3::from(h),
            }
        }
        "sphere" => Shape::Sphere {
            radius_m: positive(ctx, "radius_m", raw.radius_m.unwrap_or_default())?,
        },
        "cylinder" => Shape::Cylinder {
            radius_m: positive(ctx, "radius_m", raw.radius_m.unwrap_or_default())?,
            half_height_m: positive(ctx, "half_height_m", raw.half_height_m.unwrap_or_default())?,
        },
        "capsule" => Shape::Capsule {
            radius_m: positive(ctx, "radius_m", raw.radius_m.unwrap_or_default())?,
            half_height_m: positive(ctx, "half_height_m", raw.half_height_m.unwrap_or_default())?,
        },
        _ => {
            let pts = raw.points_m.unwrap_or_default();
            let mut points_m = Vec::with_capacity(pts.len());
            for p in pts {
                points_m.push(Point3::from(finite3(ctx, "points_m", p)?));
            }
            let shape = Shape::Hull { points_m };
            unit_solid(&shape).map_err(|e| ctx.err("points_m", e.to_string()))?;
            // The f32 collider must also exist, so shape building later cannot fail.
            if let Shape::Hull { points_m } = &shape {
                if SharedShape::convex_hull(&to_f32_points(points_m)).is_none() {
                    return Err(ctx.err(
                        "points_m",
                        "parry cannot build a convex collider from these points",
                    ));
                }
            }
            shape
        }
    };
    let position = finite3(ctx, "position_m", raw.position_m.unwrap_or_default())?;
    let rpy = finite3(
        ctx,
        "rotation_rpy_rad",
        raw.rotation_rpy_rad.unwrap_or_default(),
    )?;
    let (material, density, base_friction) = match (raw.material, raw.density_kg_m3) {
        (Some(_), Some(_)) => {
            return Err(ctx.err(
                "material",
                "give exactly one of `material` and `density_kg_m3`, not both",
            ))
        }
        (None, None) => {
            return Err(ctx.err(
                "material",
                "give exactly one of `material` and `density_kg_m3`",
            ))
        }
        (Some(name), None) => {
            let m = materials.get(&name).ok_or_else(|| {
                let known: Vec<&str> = materials.keys().map(String::as_str).collect();
                ctx.err(
                    "material",
                    format!("unknown material `{name}` (known: {})", known.join(", ")),
                )
            })?;
            (name, m.density_kg_m3, Some(m.friction))
        }
        (None, Some(d)) => (
            "custom".to_string(),
            positive(ctx, "density_kg_m3", d)?,
            None,
        ),
    };
    let friction = match (raw.friction, base_friction) {
        (Some(f), _) => friction_ok(ctx, "friction", f)?,
        (None, Some(f)) => f,
        (None, None) => {
            return Err(ctx.err(
                "friction",
                "required when the part gives `density_kg_m3` instead of a material",
            ))
        }
    };
    Ok(Part {
        shape,
        pose_in_object: Isometry3::from_parts(Translation3::from(position), rpy_rotation(rpy)),
        material,
        density_kg_m3: density,
        friction,
    })
}

fn parse_object(
    label: &str,
    index: usize,
    value: toml::Value,
    materials: &BTreeMap<String, Material>,
) -> Result<ObjectSpec, ObjectError> {
    let name_hint = value
        .get("name")
        .and_then(|v| v.as_str())
        .map(str::to_string);
    let location = match &name_hint {
        Some(n) => format!("object `{n}`"),
        None => format!("objects[{index}]"),
    };
    let ctx = Ctx { label, location };
    let raw: RawObject = ctx.de(value)?;
    if !valid_name(&raw.name) {
        return Err(ctx.err(
            "name",
            format!(
                "`{}` must be non-empty ASCII letters, digits, `_` or `-`",
                raw.name
            ),
        ));
    }
    let set = ObjectSet::parse(&raw.set).map_err(|_| {
        ctx.err(
            "set",
            format!("`{}` is neither \"seen\" nor \"unseen\"", raw.set),
        )
    })?;
    if raw.parts.is_empty() {
        return Err(ctx.err("parts", "an object needs at least one part"));
    }
    let mut parts = Vec::with_capacity(raw.parts.len());
    for (i, pv) in raw.parts.into_iter().enumerate() {
        let pctx = Ctx {
            label,
            location: format!("object `{}` part {i}", raw.name),
        };
        parts.push(parse_part(&pctx, pv, materials)?);
    }
    check_no_overlap(&ctx, &parts)?;
    let mass = compound_mass_properties(&parts).map_err(|e| ctx.err("parts", e.to_string()))?;
    if !(MIN_MASS_KG..=MAX_MASS_KG).contains(&mass.mass_kg) {
        return Err(ctx.err(
            "parts",
            format!(
                "total mass {:.4} kg is outside {MIN_MASS_KG}..={MAX_MASS_KG} kg (1 g minimum, UR5 payload 5 kg)",
                mass.mass_kg
            ),
        ));
    }
    let homogeneous = parts
        .windows(2)
        .all(|w| w[0].density_kg_m3 == w[1].density_kg_m3);
    let spec = ObjectSpec {
        name: raw.name,
        set,
        description: raw.description,
        parts,
        mass,
        homogeneous,
    };
    let width = spec.min_grasp_width_m();
    if width > MAX_GRASP_WIDTH_M {
        return Err(ctx.err(
            "parts",
            format!(
                "cannot be grasped by the 2F-85 (85 mm stroke): narrowest width over object and principal axes is {:.1} mm > {:.1} mm",
                width * 1e3,
                MAX_GRASP_WIDTH_M * 1e3
            ),
        ));
    }
    Ok(spec)
}

/// Rejects parts that interpenetrate: their shared volume would be counted twice.
fn check_no_overlap(ctx: &Ctx, parts: &[Part]) -> Result<(), ObjectError> {
    let shapes: Vec<(Pose, SharedShape)> = parts.iter().map(ObjectSpec::part_shape).collect();
    for i in 0..shapes.len() {
        for j in i + 1..shapes.len() {
            let (p1, s1) = &shapes[i];
            let (p2, s2) = &shapes[j];
            // An unsupported pair cannot happen for convex primitives; skip rather than fail.
            if let Ok(Some(c)) =
                rapier3d::parry::query::contact(p1, s1.as_ref(), p2, s2.as_ref(), 0.0)
            {
                if f64::from(c.dist) < -OVERLAP_TOLERANCE_M {
                    return Err(ctx.err(
                        "parts",
                        format!(
                            "parts {i} and {j} overlap by {:.2} mm (overlapping volume would count twice)",
                            -c.dist * 1e3
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

fn parse_library(
    text: &str,
    label: &str,
    base_materials: &BTreeMap<String, Material>,
) -> Result<ObjectLibrary, ObjectError> {
    let table: toml::Table = toml::from_str(text).map_err(|e| {
        let offset = e.span().map(|s| s.start).unwrap_or(0).min(text.len());
        let before = &text[..offset];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        ObjectError::Syntax {
            label: label.to_string(),
            line,
            column,
            message: e.message().lines().collect::<Vec<_>>().join("; "),
        }
    })?;
    let top = Ctx {
        label,
        location: "top level".to_string(),
    };
    let raw: RawFile = top.de(toml::Value::Table(table))?;
    let mut materials = base_materials.clone();
    for (name, value) in raw.materials {
        let ctx = Ctx {
            label,
            location: format!("material `{name}`"),
        };
        if !valid_name(&name) || name == "custom" {
            return Err(ctx.err(
                "materials",
                "material names are ASCII letters, digits, `_`, `-`; `custom` is reserved",
            ));
        }
        let m = parse_material(&ctx, value)?;
        materials.insert(name, m);
    }
    if raw.objects.is_empty() {
        return Err(top.err("objects", "the file defines no objects"));
    }
    let mut objects: Vec<ObjectSpec> = Vec::with_capacity(raw.objects.len());
    let mut names = BTreeSet::new();
    for (i, value) in raw.objects.into_iter().enumerate() {
        let spec = parse_object(label, i, value, &materials)?;
        if !names.insert(spec.name.clone()) {
            return Err(ObjectError::Invalid {
                label: label.to_string(),
                location: format!("objects[{i}]"),
                field: "name".to_string(),
                message: format!("duplicate object name `{}`", spec.name),
            });
        }
        objects.push(spec);
    }
    Ok(ObjectLibrary { materials, objects })
}

impl ObjectLibrary {
    /// The embedded built-in library (parsed once; a test proves it loads).
    pub fn builtin() -> Self {
        static BUILTIN: OnceLock<ObjectLibrary> = OnceLock::new();
        BUILTIN
            .get_or_init(|| {
                parse_library(BUILTIN_TOML, BUILTIN_LABEL, &BTreeMap::new())
                    .unwrap_or_else(|e| panic!("the embedded object library is invalid: {e}"))
            })
            .clone()
    }

    /// Parses a library from TOML text; built-in materials are available (the file's win).
    /// The result holds only the file's objects; `label` names the text in errors.
    pub fn from_toml_str(text: &str, label: &str) -> Result<Self, ObjectError> {
        parse_library(text, label, &Self::builtin().materials)
    }

    /// Reads and parses a library file (see [`ObjectLibrary::from_toml_str`]).
    pub fn from_file(path: &Path) -> Result<Self, ObjectError> {
        let label = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ObjectError::Io {
            label: label.clone(),
            message: e.to_string(),
        })?;
        Self::from_toml_str(&text, &label)
    }

    /// The object called `name`; the error lists the available names.
    pub fn get(&self, name: &str) -> Result<&ObjectSpec, ObjectError> {
        self.objects
            .iter()
            .find(|o| o.name == name)
            .ok_or_else(|| ObjectError::UnknownObject {
                name: name.to_string(),
                available: self
                    .objects
                    .iter()
                    .map(|o| o.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The objects of one set, in library order.
    pub fn by_set(&self, set: ObjectSet) -> Vec<&ObjectSpec> {
        self.objects.iter().filter(|o| o.set == set).collect()
    }

    /// Markdown table of the objects (the one in docs/objects.md is generated with this).
    pub fn markdown_table(&self) -> String {
        let mut s = String::from(
            "| name | set | parts | materials | mass [g] | CoM [mm] | principal inertia [kg·mm²] | size x×y×z [mm] |\n\
             |---|---|---|---|---:|---|---|---|\n",
        );
        for o in &self.objects {
            let c = o.mass.com_in_object_m * 1e3;
            let i = o.mass.principal_moments_kg_m2 * 1e6;
            let size: Vec<String> = [Vector3::x(), Vector3::y(), Vector3::z()]
                .iter()
                .map(|d| format!("{:.0}", o.width_along_m(d) * 1e3))
                .collect();
            s += &format!(
                "| `{}` | {} | {} | {} | {:.1} | ({}, {}, {}) | {:.1}, {:.1}, {:.1} | {} |\n",
                o.name,
                o.set,
                o.parts.len(),
                o.materials().join(", "),
                o.mass.mass_kg * 1e3,
                tidy(c.x),
                tidy(c.y),
                tidy(c.z),
                i.x,
                i.y,
                i.z,
                size.join("×"),
            );
        }
        s
    }
}

/// One decimal, without the "-0.0" that round-off below 0.05 would print.
fn tidy(v: f64) -> String {
    if v.abs() < 0.05 {
        "0.0".to_string()
    } else {
        format!("{v:.1}")
    }
}

fn to_f32_points(points: &[Point3<f64>]) -> Vec<Vector> {
    points
        .iter()
        .map(|p| Vector::new(p.x as f32, p.y as f32, p.z as f32))
        .collect()
}

/// Converts an f64 nalgebra isometry to rapier's f32 pose.
pub fn to_rapier_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation;
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

/// Largest value of x·d over the part's solid, with the part placed at `pose` (exact).
fn part_support(part: &Part, pose: &Isometry3<f64>, d: &Vector3<f64>) -> f64 {
    let c = pose.translation.vector;
    let axis = pose.rotation * Vector3::z();
    match &part.shape {
        Shape::Box { half_extents_m: h } => {
            let local = pose.rotation.inverse() * d;
            c.dot(d) + h.x * local.x.abs() + h.y * local.y.abs() + h.z * local.z.abs()
        }
        Shape::Sphere { radius_m } => c.dot(d) + radius_m * d.norm(),
        Shape::Cylinder {
            radius_m,
            half_height_m,
        } => {
            let along = axis.dot(d);
            c.dot(d) + half_height_m * along.abs() + radius_m * (d - axis * along).norm()
        }
        Shape::Capsule {
            radius_m,
            half_height_m,
        } => c.dot(d) + half_height_m * axis.dot(d).abs() + radius_m * d.norm(),
        Shape::Hull { points_m } => points_m
            .iter()
            .map(|p| (pose * p).coords.dot(d))
            .fold(f64::NEG_INFINITY, f64::max),
    }
}

/// Largest distance from `p` to a point of the part's solid (part in object frame; exact).
fn part_farthest(part: &Part, p: &Vector3<f64>) -> f64 {
    let pose = &part.pose_in_object;
    let c = pose.translation.vector;
    let axis = pose.rotation * Vector3::z();
    match &part.shape {
        Shape::Box { half_extents_m: h } => {
            // The farthest point of a box is the corner opposite p in every local axis.
            let local = pose.rotation.inverse() * (p - c);
            Vector3::new(
                local.x.abs() + h.x,
                local.y.abs() + h.y,
                local.z.abs() + h.z,
            )
            .norm()
        }
        Shape::Sphere { radius_m } => (p - c).norm() + radius_m,
        Shape::Cylinder {
            radius_m,
            half_height_m,
        } => {
            // The farthest point lies on one of the two rim circles.
            [1.0, -1.0]
                .iter()
                .map(|s| {
                    let v = p - (c + axis * (s * half_height_m));
                    let along = v.dot(&axis);
                    let radial = (v - axis * along).norm();
                    (along * along + (radial + radius_m).powi(2)).sqrt()
                })
                .fold(0.0, f64::max)
        }
        Shape::Capsule {
            radius_m,
            half_height_m,
        } => [1.0, -1.0]
            .iter()
            .map(|s| (p - (c + axis * (s * half_height_m))).norm() + radius_m)
            .fold(0.0, f64::max),
        Shape::Hull { points_m } => points_m
            .iter()
            .map(|q| ((pose * q).coords - p).norm())
            .fold(0.0, f64::max),
    }
}

impl ObjectSpec {
    /// The rapier (f32) shape of one part and its pose in the object frame, ready to become a
    /// collider attached to a body whose frame is the object frame.
    pub fn part_shape(part: &Part) -> (Pose, SharedShape) {
        let pose = to_rapier_pose(&part.pose_in_object);
        match &part.shape {
            Shape::Box { half_extents_m: h } => (
                pose,
                SharedShape::cuboid(h.x as f32, h.y as f32, h.z as f32),
            ),
            Shape::Sphere { radius_m } => (pose, SharedShape::ball(*radius_m as f32)),
            Shape::Cylinder {
                radius_m,
                half_height_m,
            } => {
                // parry's cylinder axis is y; ours is z: rotate +90° about x (y → z).
                let y_to_z =
                    Pose::from_rotation(Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2));
                (
                    pose * y_to_z,
                    SharedShape::cylinder(*half_height_m as f32, *radius_m as f32),
                )
            }
            Shape::Capsule {
                radius_m,
                half_height_m,
            } => (
                pose,
                SharedShape::capsule_z(*half_height_m as f32, *radius_m as f32),
            ),
            Shape::Hull { points_m } => (
                pose,
                SharedShape::convex_hull(&to_f32_points(points_m))
                    .expect("hull points were validated when the library was loaded"),
            ),
        }
    }

    /// One (pose in object frame, shape, friction μ) per part, in part order: one rapier
    /// collider each, with that part's friction.
    pub fn part_shapes(&self) -> Vec<(Pose, SharedShape, f64)> {
        self.parts
            .iter()
            .map(|p| {
                let (pose, shape) = Self::part_shape(p);
                (pose, shape, p.friction)
            })
            .collect()
    }

    /// The f32 compound of all parts, in the object frame.
    pub fn shared_shape(&self) -> SharedShape {
        SharedShape::compound(self.parts.iter().map(Self::part_shape).collect())
    }

    /// The exact mass properties as rapier's f32 type (object frame), for a rigid body whose
    /// colliders carry no density of their own.
    pub fn rapier_mass_properties(&self) -> rapier3d::prelude::MassProperties {
        let m = &self.mass;
        let a = m.principal_axes_in_object;
        let col = |k: usize| {
            rapier3d::math::Vector::new(a[(0, k)] as f32, a[(1, k)] as f32, a[(2, k)] as f32)
        };
        let frame = Rotation::from_mat3(&rapier3d::math::Matrix::from_cols(col(0), col(1), col(2)))
            .normalize();
        let c = m.com_in_object_m;
        let i = m.principal_moments_kg_m2;
        rapier3d::prelude::MassProperties::with_principal_inertia_frame(
            Vector::new(c.x as f32, c.y as f32, c.z as f32),
            m.mass_kg as f32,
            Vector::new(i.x as f32, i.y as f32, i.z as f32),
            frame,
        )
    }

    /// Lowest world z of the object's surface at `object_pose_world` (exact per primitive).
    pub fn min_z_world(&self, object_pose_world: &Isometry3<f64>) -> f64 {
        let down = -Vector3::z();
        self.parts
            .iter()
            .map(|p| -part_support(p, &(object_pose_world * p.pose_in_object), &down))
            .fold(f64::INFINITY, f64::min)
    }

    /// The support function of the object's solid at `object_pose_world`: the largest
    /// `x · d` over its points x, world frame (exact per primitive; `d` need not be unit).
    pub fn support_world_m(&self, object_pose_world: &Isometry3<f64>, d: &Vector3<f64>) -> f64 {
        self.parts
            .iter()
            .map(|p| part_support(p, &(object_pose_world * p.pose_in_object), d))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The centre of the object's volume (every part at one density), object frame (m): where
    /// a planner that knows the shape, not the mass distribution, puts the centre of mass.
    pub fn shape_centroid_in_object_m(&self) -> Vector3<f64> {
        self.shape_model(self.mass.mass_kg).mass.com_in_object_m
    }

    /// The object as a planner that knows its shape and surfaces but not its mass
    /// distribution models it: every part at one density, `mass_kg` in all (the mass
    /// properties of the volume; a homogeneous object's own). Where that cannot be computed
    /// (a degenerate part), the object itself.
    pub fn shape_model(&self, mass_kg: f64) -> ObjectSpec {
        let at = |density: f64| -> Vec<Part> {
            self.parts
                .iter()
                .map(|p| Part {
                    density_kg_m3: density,
                    ..p.clone()
                })
                .collect()
        };
        let volume_m3 = match mass::compound_mass_properties(&at(1.0)) {
            Ok(m) => m.mass_kg,
            Err(_) => return self.clone(),
        };
        let parts = at(mass_kg / volume_m3);
        match mass::compound_mass_properties(&parts) {
            Ok(mass) => ObjectSpec {
                parts,
                mass,
                homogeneous: true,
                ..self.clone()
            },
            Err(_) => self.clone(),
        }
    }

    /// Largest distance of the object's surface from its centre of mass (m).
    pub fn bounding_radius_m(&self) -> f64 {
        let com = self.mass.com_in_object_m;
        self.parts
            .iter()
            .map(|p| part_farthest(p, &com))
            .fold(0.0, f64::max)
    }

    /// Width of the object along `direction` (object frame; any non-zero length), in m.
    pub fn width_along_m(&self, direction: &Vector3<f64>) -> f64 {
        let d = direction.normalize();
        let hi = self
            .parts
            .iter()
            .map(|p| part_support(p, &p.pose_in_object, &d))
            .fold(f64::NEG_INFINITY, f64::max);
        let lo = self
            .parts
            .iter()
            .map(|p| part_support(p, &p.pose_in_object, &-d))
            .fold(f64::NEG_INFINITY, f64::max);
        hi + lo
    }

    /// Narrowest width over the object axes and the principal axes (m): what the gripper's
    /// stroke must span. Object axes are included because a near-isotropic inertia (cube,
    /// sphere, regular polyhedra) leaves the principal axes arbitrary.
    pub fn min_grasp_width_m(&self) -> f64 {
        let a = &self.mass.principal_axes_in_object;
        [
            Vector3::x(),
            Vector3::y(),
            Vector3::z(),
            a.column(0).into_owned(),
            a.column(1).into_owned(),
            a.column(2).into_owned(),
        ]
        .iter()
        .map(|d| self.width_along_m(d))
        .fold(f64::INFINITY, f64::min)
    }

    /// Distinct material names of the parts, sorted.
    pub fn materials(&self) -> Vec<&str> {
        let set: BTreeSet<&str> = self.parts.iter().map(|p| p.material.as_str()).collect();
        set.into_iter().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    const LABEL: &str = "test-file.toml";

    fn lib(text: &str) -> Result<ObjectLibrary, ObjectError> {
        ObjectLibrary::from_toml_str(text, LABEL)
    }

    fn one_object(part: &str) -> String {
        format!("[[objects]]\nname = \"thing\"\nset = \"seen\"\n[[objects.parts]]\n{part}\n")
    }

    /// Asserts the text fails to load with a one-line message naming the label and `field`.
    fn assert_err(text: &str, field: &str) -> String {
        let msg = match lib(text) {
            Ok(_) => panic!("expected an error mentioning `{field}` for:\n{text}"),
            Err(e) => e.to_string(),
        };
        assert!(msg.contains(LABEL), "no file label in: {msg}");
        assert!(msg.contains(field), "no field `{field}` in: {msg}");
        assert!(!msg.contains('\n'), "message is not one line: {msg}");
        msg
    }

    const GOOD_BOX: &str =
        "shape = \"box\"\nhalf_extents_m = [0.02, 0.03, 0.06]\nmaterial = \"wood\"";

    #[test]
    fn builtin_loads_with_expected_sets_and_names() {
        let lib = ObjectLibrary::builtin();
        assert_eq!(lib.by_set(ObjectSet::Seen).len(), 20);
        assert_eq!(lib.by_set(ObjectSet::Unseen).len(), 11);
        assert_eq!(lib.objects.len(), 31);
        assert_eq!(lib.objects[0].name, "cuboid");
        assert_eq!(lib.objects[0].set, ObjectSet::Seen);
        let names: BTreeSet<&str> = lib.objects.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(names.len(), lib.objects.len(), "names must be unique");
        for m in ["rubber", "aluminium", "wood", "abs", "abs_printed"] {
            assert!(lib.materials.contains_key(m), "missing material {m}");
        }
        assert!(lib.get("hammer").is_ok());
    }

    #[test]
    fn the_shape_model_fills_the_volume_at_one_density() {
        let lib = ObjectLibrary::builtin();
        // A homogeneous object is its own shape model.
        let block = lib.get("cuboid_aluminium").unwrap();
        let model = block.shape_model(block.mass.mass_kg);
        assert!((model.mass.mass_kg - block.mass.mass_kg).abs() < 1e-12);
        assert!((model.mass.com_in_object_m - block.mass.com_in_object_m).norm() < 1e-12);
        let di = model.mass.inertia_com_object_kg_m2 - block.mass.inertia_com_object_kg_m2;
        assert!(di.norm() < 1e-12 * block.mass.inertia_com_object_kg_m2.norm());
        // A 30 × 40 × 70 mm box of 1 kg: I_z = m (a² + b²) / 12 in closed form.
        let kg = block.shape_model(1.0);
        let iz = (0.03f64.powi(2) + 0.04f64.powi(2)) / 12.0;
        assert!((kg.mass.inertia_com_object_kg_m2[(2, 2)] - iz).abs() < 1e-12);
        // The hammer's aluminium head pulls its CoM toward the head; its shape model's sits
        // at the volume's centroid: handle 28 × 200 mm, head 25 × 25 × 100 mm at z = 112.5 mm.
        let hammer = lib.get("hammer").unwrap();
        assert!(!hammer.homogeneous);
        let model = hammer.shape_model(0.3);
        let v_handle = PI * 0.014f64.powi(2) * 0.2;
        let v_head = 0.1 * 0.025 * 0.025;
        let z = v_head * 0.1125 / (v_handle + v_head);
        assert!(model.homogeneous && (model.mass.mass_kg - 0.3).abs() < 1e-12);
        assert!((model.mass.com_in_object_m - Vector3::new(0.0, 0.0, z)).norm() < 1e-12);
        assert!(hammer.mass.com_in_object_m.z > z + 0.01);
        assert_eq!(model.parts.len(), hammer.parts.len());
        assert_eq!(model.parts[1].friction, hammer.parts[1].friction);
    }

    #[test]
    fn builtin_objects_meet_the_design_rules() {
        let lib = ObjectLibrary::builtin();
        let mut inhomogeneous = 0;
        for o in &lib.objects {
            let g = o.mass.mass_kg * 1e3;
            assert!((40.0..=600.0).contains(&g), "{}: {g:.1} g", o.name);
            assert!(
                o.min_grasp_width_m() <= 0.075,
                "{}: too wide to grasp",
                o.name
            );
            let a = &o.mass.principal_axes_in_object;
            for d in [
                Vector3::x(),
                Vector3::y(),
                Vector3::z(),
                a.column(0).into_owned(),
                a.column(1).into_owned(),
                a.column(2).into_owned(),
            ] {
                assert!(
                    o.width_along_m(&d) <= 0.250,
                    "{}: longer than 250 mm",
                    o.name
                );
            }
            assert!(o.bounding_radius_m() <= 0.25, "{}", o.name);
            if !o.homogeneous {
                inhomogeneous += 1;
            }
            assert!(o.mass.principal_moments_kg_m2.iter().all(|&m| m > 0.0));
        }
        assert!(
            inhomogeneous >= 5,
            "only {inhomogeneous} non-homogeneous objects"
        );
    }

    #[test]
    fn unseen_objects_are_not_copies_of_seen_ones() {
        let lib = ObjectLibrary::builtin();
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(a.abs());
        for u in lib.by_set(ObjectSet::Unseen) {
            for s in lib.by_set(ObjectSet::Seen) {
                let (mu, ms) = (&u.mass, &s.mass);
                let diff = (0..3)
                    .map(|k| rel(mu.principal_moments_kg_m2[k], ms.principal_moments_kg_m2[k]))
                    .fold(rel(mu.mass_kg, ms.mass_kg), f64::max);
                assert!(
                    diff > 0.05,
                    "unseen `{}` is too close to seen `{}`",
                    u.name,
                    s.name
                );
            }
        }
    }

    #[test]
    fn parry_mass_properties_of_shapes_match_ours() {
        // Cross-checks the geometry conventions (notably the cylinder y→z rotation) against
        // parry's own f32 mass properties of the colliders we hand to rapier.
        for o in &ObjectLibrary::builtin().objects {
            let volume: f64 = o
                .parts
                .iter()
                .map(|p| unit_solid(&p.shape).unwrap().volume_m3)
                .sum();
            let parry_volume = f64::from(o.shared_shape().mass_properties(1.0).mass());
            assert!(
                (parry_volume - volume).abs() < 0.01 * volume,
                "{}: volume {parry_volume} vs {volume}",
                o.name
            );

            let total: rapier3d::prelude::MassProperties = o
                .parts
                .iter()
                .map(|p| {
                    let (pose, s) = ObjectSpec::part_shape(p);
                    s.mass_properties(p.density_kg_m3 as f32)
                        .transform_by(&pose)
                })
                .sum();
            let m = &o.mass;
            assert!(
                (f64::from(total.mass()) - m.mass_kg).abs() < 0.01 * m.mass_kg,
                "{}",
                o.name
            );
            let c = total.local_com;
            let dc = Vector3::new(c.x as f64, c.y as f64, c.z as f64) - m.com_in_object_m;
            assert!(
                dc.norm() < 5e-4,
                "{}: CoM differs by {} m",
                o.name,
                dc.norm()
            );
            let it = total.reconstruct_inertia_matrix();
            let scale = m.principal_moments_kg_m2.z;
            for r in 0..3 {
                for k in 0..3 {
                    let ours = m.inertia_com_object_kg_m2[(r, k)];
                    let theirs = f64::from(it.col(k)[r]);
                    assert!(
                        (ours - theirs).abs() < 0.02 * scale,
                        "{}: I[{r}{k}] {ours} vs {theirs}",
                        o.name
                    );
                }
            }
            let rm = o.rapier_mass_properties();
            assert!((f64::from(rm.mass()) - m.mass_kg).abs() < 1e-6 * m.mass_kg);
            let rit = rm.reconstruct_inertia_matrix();
            for r in 0..3 {
                for k in 0..3 {
                    let d = (f64::from(rit.col(k)[r]) - m.inertia_com_object_kg_m2[(r, k)]).abs();
                    assert!(
                        d < 1e-5 * scale,
                        "{}: rapier_mass_properties I[{r}{k}]",
                        o.name
                    );
                }
            }
        }
    }

    #[test]
    fn cylinder_collider_axis_is_object_z() {
        let l = lib(&one_object(
            "shape = \"cylinder\"\nradius_m = 0.01\nhalf_height_m = 0.05\nmaterial = \"abs\"",
        ))
        .unwrap();
        let (pose, shape) = ObjectSpec::part_shape(&l.objects[0].parts[0]);
        let aabb = shape.compute_aabb(&pose);
        let half = (aabb.maxs - aabb.mins) * 0.5;
        assert!(
            (half.z - 0.05).abs() < 1e-6
                && (half.x - 0.01).abs() < 1e-6
                && (half.y - 0.01).abs() < 1e-6,
            "{half:?}"
        );
    }

    #[test]
    fn rpy_is_rz_ry_rx_and_applies_to_parts() {
        let (r, p, y) = (0.3, -0.4, 1.2);
        let text = one_object(&format!(
            "{GOOD_BOX}\nrotation_rpy_rad = [{r}, {p}, {y}]\nposition_m = [0.01, 0.0, 0]"
        ));
        let l = lib(&text).unwrap();
        let pose = l.objects[0].parts[0].pose_in_object;
        let rx = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), r);
        let ry = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), p);
        let rz = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), y);
        let expect = rz * ry * rx;
        assert!((pose.rotation.to_rotation_matrix().matrix() - expect.matrix()).norm() < 1e-12);
        assert!((pose.translation.vector - Vector3::new(0.01, 0.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn min_z_of_sphere_and_rotated_box() {
        let l = lib(&one_object(
            "shape = \"sphere\"\nradius_m = 0.03\nmaterial = \"rubber\"",
        ))
        .unwrap();
        let pose = Isometry3::from_parts(
            Translation3::new(0.2, -0.1, 1.5),
            UnitQuaternion::from_euler_angles(0.4, 1.0, -2.0),
        );
        assert!((l.objects[0].min_z_world(&pose) - (1.5 - 0.03)).abs() < 1e-12);

        let (b, c) = (0.03, 0.06);
        let l = lib(&one_object(GOOD_BOX)).unwrap();
        let h = 0.8;
        let pose = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, h),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_4),
        );
        let expect = h - (b + c) * FRAC_PI_4.sin();
        assert!((l.objects[0].min_z_world(&pose) - expect).abs() < 1e-12);
    }

    #[test]
    fn min_z_of_cylinder_capsule_and_hull_compound() {
        // Cylinder lying on its side (axis along world x): lowest point is r below the axis;
        // standing: half height below. Capsule tilted by θ: hh·cosθ + r.
        let l = lib(&one_object(
            "shape = \"cylinder\"\nradius_m = 0.02\nhalf_height_m = 0.05\nmaterial = \"abs\"",
        ))
        .unwrap();
        let o = &l.objects[0];
        let lying = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), FRAC_PI_2),
        );
        assert!((o.min_z_world(&lying) - 0.98).abs() < 1e-12);
        assert!((o.min_z_world(&Isometry3::translation(0.0, 0.0, 1.0)) - 0.95).abs() < 1e-12);
        let tilted = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5),
        );
        let expect = 1.0 - 0.05 * 0.5f64.cos() - 0.02 * 0.5f64.sin();
        assert!((o.min_z_world(&tilted) - expect).abs() < 1e-12);

        let l = lib(&one_object(
            "shape = \"capsule\"\nradius_m = 0.02\nhalf_height_m = 0.05\nmaterial = \"abs\"",
        ))
        .unwrap();
        assert!(
            (l.objects[0].min_z_world(&tilted) - (1.0 - 0.05 * 0.5f64.cos() - 0.02)).abs() < 1e-12
        );

        let ham = ObjectLibrary::builtin();
        let ham = ham.get("hammer").unwrap();
        // Upside down: the head (top face at z = 0.125) becomes the lowest point.
        let flipped = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.5),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
        );
        assert!((ham.min_z_world(&flipped) - (0.5 - 0.125)).abs() < 1e-12);
    }

    #[test]
    fn bounding_radius_is_exact_for_simple_shapes() {
        let l = lib(&one_object(GOOD_BOX)).unwrap();
        let expect = (0.02f64.powi(2) + 0.03f64.powi(2) + 0.06f64.powi(2)).sqrt();
        assert!((l.objects[0].bounding_radius_m() - expect).abs() < 1e-12);
        let l = lib(&one_object(
            "shape = \"cylinder\"\nradius_m = 0.02\nhalf_height_m = 0.05\nmaterial = \"abs\"",
        ))
        .unwrap();
        assert!(
            (l.objects[0].bounding_radius_m() - (0.02f64.powi(2) + 0.05f64.powi(2)).sqrt()).abs()
                < 1e-12
        );
        let db = ObjectLibrary::builtin();
        let db = db.get("dumbbell").unwrap();
        assert!((db.bounding_radius_m() - 0.1).abs() < 1e-12);
    }

    #[test]
    fn user_file_uses_and_overrides_builtin_materials() {
        let l = lib(&one_object(GOOD_BOX)).unwrap();
        let wood = ObjectLibrary::builtin().materials["wood"].clone();
        assert_eq!(l.objects[0].parts[0].density_kg_m3, wood.density_kg_m3);
        assert_eq!(
            l.objects.len(),
            1,
            "a user library holds only its own objects"
        );
        let text = format!(
            "[materials.wood]\ndensity_kg_m3 = 900.0\nfriction = 0.8\n{}",
            one_object(GOOD_BOX)
        );
        let l = lib(&text).unwrap();
        assert_eq!(l.objects[0].parts[0].density_kg_m3, 900.0);
        assert_eq!(l.objects[0].parts[0].friction, 0.8);
        assert!(l.materials.contains_key("aluminium"));
        // Custom density with its own friction; friction override on a material.
        let l = lib(&one_object(
            "shape = \"sphere\"\nradius_m = 0.03\ndensity_kg_m3 = 800\nfriction = 0.3",
        ))
        .unwrap();
        let p = &l.objects[0].parts[0];
        assert_eq!(
            (p.material.as_str(), p.density_kg_m3, p.friction),
            ("custom", 800.0, 0.3)
        );
        let l = lib(&one_object(&format!("{GOOD_BOX}\nfriction = 0.25"))).unwrap();
        assert_eq!(l.objects[0].parts[0].friction, 0.25);
        assert!(l.objects[0].homogeneous);
    }

    #[test]
    fn from_file_reads_and_labels_errors_with_the_path() {
        let dir = std::env::temp_dir().join(format!("tossnet-object-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.toml");
        std::fs::write(&good, one_object(GOOD_BOX)).unwrap();
        assert_eq!(
            ObjectLibrary::from_file(&good).unwrap().objects[0].name,
            "thing"
        );
        let bad = dir.join("bad.toml");
        std::fs::write(
            &bad,
            one_object(
                "shape = \"box\"\nhalf_extents_m = [0.02, -0.03, 0.06]\nmaterial = \"wood\"",
            ),
        )
        .unwrap();
        let msg = ObjectLibrary::from_file(&bad).unwrap_err().to_string();
        assert!(
            msg.contains("bad.toml") && msg.contains("half_extents_m") && msg.contains("part 0"),
            "{msg}"
        );
        let missing = ObjectLibrary::from_file(&dir.join("nope.toml"))
            .unwrap_err()
            .to_string();
        assert!(missing.contains("nope.toml"), "{missing}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn get_unknown_lists_available_names() {
        let msg = ObjectLibrary::builtin()
            .get("teapot")
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("teapot") && msg.contains("cuboid") && msg.contains("hammer"),
            "{msg}"
        );
    }

    #[test]
    fn errors_name_file_object_part_and_field() {
        let m = assert_err(
            &one_object(
                "shape = \"box\"\nhalf_extents_m = [0.02, 0.03, 0.06]\nmaterial = \"unobtainium\"",
            ),
            "material",
        );
        assert!(
            m.contains("object `thing` part 0") && m.contains("unobtainium"),
            "{m}"
        );
        assert_err(
            &one_object("shape = \"box\"\nhalf_extents_m = [0.02, 0.03, 0.06]"),
            "material",
        );
        assert_err(
            &one_object(&format!("{GOOD_BOX}\ndensity_kg_m3 = 500.0")),
            "material",
        );
        assert_err(
            &one_object("shape = \"box\"\nhalf_extents_m = [0.02, 0.0, 0.06]\nmaterial = \"wood\""),
            "half_extents_m",
        );
        assert_err(
            &one_object("shape = \"sphere\"\nradius_m = nan\nmaterial = \"wood\""),
            "radius_m",
        );
        assert_err(
            &one_object(
                "shape = \"cylinder\"\nradius_m = 0.02\nhalf_height_m = -0.01\nmaterial = \"wood\"",
            ),
            "half_height_m",
        );
        assert_err(
            &one_object(
                "shape = \"capsule\"\nradius_m = inf\nhalf_height_m = 0.01\nmaterial = \"wood\"",
            ),
            "radius_m",
        );
        assert_err(
            &one_object(
                "shape = \"sphere\"\nradius_m = 0.03\ndensity_kg_m3 = -5.0\nfriction = 0.5",
            ),
            "density_kg_m3",
        );
        assert_err(
            &one_object("shape = \"sphere\"\nradius_m = 0.03\ndensity_kg_m3 = 500.0"),
            "friction",
        );
        assert_err(
            &one_object(&format!("{GOOD_BOX}\nfriction = -0.1")),
            "friction",
        );
        assert_err(
            &one_object("shape = \"cylinder\"\nradius_m = 0.02\nmaterial = \"wood\""),
            "half_height_m",
        );
        assert_err(
            &one_object(&format!("{GOOD_BOX}\nradius_m = 0.01")),
            "radius_m",
        );
        assert_err(
            &one_object(&format!("{GOOD_BOX}\nposition_m = [0.0, nan, 0.0]")),
            "position_m",
        );
        assert_err(
            &one_object(&format!("{GOOD_BOX}\nrotation_rpy_rad = [0.0, 0.0]")),
            "rotation_rpy_rad",
        );
        let m = assert_err(
            &one_object("shape = \"cone\"\nradius_m = 0.02\nmaterial = \"wood\""),
            "shape",
        );
        assert!(m.contains("cone"), "{m}");
        let m = assert_err(
            &one_object(&format!("{GOOD_BOX}\ncolour = \"red\"")),
            "colour",
        );
        assert!(m.contains("part 0"), "{m}");
        assert_err(
            &format!(
                "{}colour = 1\n",
                "[[objects]]\nname = \"thing\"\nset = \"seen\"\n"
            ),
            "colour",
        );
        assert_err(
            &format!(
                "[materials.wood]\ndensity_kg_m3 = 600.0\nfriction = 0.7\nhardness = 3\n{}",
                one_object(GOOD_BOX)
            ),
            "hardness",
        );
        assert_err(
            &format!(
                "[materials.soft]\ndensity_kg_m3 = 600.0\nfriction = -1.0\n{}",
                one_object(GOOD_BOX)
            ),
            "friction",
        );
        assert_err(&format!("version = 2\n{}", one_object(GOOD_BOX)), "version");
        assert_err(
            &one_object("shape = \"box\"\nhalf_extents_m = \"big\"\nmaterial = \"wood\""),
            "half_extents_m",
        );
    }

    #[test]
    fn hull_errors() {
        assert_err(
            &one_object(
                "shape = \"hull\"\npoints_m = [[0,0,0],[0.05,0,0],[0,0.05,0]]\nmaterial = \"abs\"",
            ),
            "points_m",
        );
        let m = assert_err(&one_object("shape = \"hull\"\npoints_m = [[0,0,0],[0.05,0,0],[0,0.05,0],[0.05,0.05,0],[0.02,0.01,0]]\nmaterial = \"abs\""), "points_m");
        assert!(m.contains("part 0"), "{m}");
        assert_err(&one_object("shape = \"hull\"\npoints_m = [[0,0,0],[0.05,0,0],[0,0.05,0],[0,0,0.05,1]]\nmaterial = \"abs\""), "points_m");
        assert_err(&one_object("shape = \"hull\"\npoints_m = [[0,0,0],[0.01,0.01,0.01],[0.02,0.02,0.02],[0.03,0.03,0.03]]\nmaterial = \"abs\""), "points_m");
        assert!(lib(&one_object("shape = \"hull\"\npoints_m = [[0,0,0],[0.05,0,0],[0,0.05,0],[0,0,0.05]]\nmaterial = \"abs\"")).is_ok());
    }

    #[test]
    fn object_level_errors() {
        let two = format!("{}{}", one_object(GOOD_BOX), one_object(GOOD_BOX));
        let m = assert_err(&two, "name");
        assert!(m.contains("duplicate") && m.contains("thing"), "{m}");
        assert_err(
            "[[objects]]\nname = \"thing\"\nset = \"seen\"\nparts = []\n",
            "parts",
        );
        assert_err("[[objects]]\nname = \"thing\"\nset = \"seen\"\n", "parts");
        let m = assert_err(
            &one_object(GOOD_BOX).replace("\"seen\"", "\"training\""),
            "set",
        );
        assert!(m.contains("training"), "{m}");
        assert_err(
            &one_object(GOOD_BOX).replace("name = \"thing\"\n", ""),
            "name",
        );
        assert_err(
            &one_object(GOOD_BOX).replace("\"thing\"", "\"has space\""),
            "name",
        );
        // 1 mm aluminium cube: 2.7 mg.
        let m = assert_err(&one_object("shape = \"box\"\nhalf_extents_m = [0.0005, 0.0005, 0.0005]\nmaterial = \"aluminium\""), "parts");
        assert!(m.contains("mass"), "{m}");
        // 70 x 120 x 240 mm aluminium block: 5.4 kg > UR5 payload.
        let m = assert_err(
            &one_object(
                "shape = \"box\"\nhalf_extents_m = [0.035, 0.06, 0.12]\nmaterial = \"aluminium\"",
            ),
            "parts",
        );
        assert!(m.contains("mass"), "{m}");
        // 100 mm printed-ABS cube: light enough, but wider than the 2F-85 can open.
        let m = assert_err(
            &one_object(
                "shape = \"box\"\nhalf_extents_m = [0.05, 0.05, 0.05]\nmaterial = \"abs_printed\"",
            ),
            "parts",
        );
        assert!(m.contains("grasp"), "{m}");
        // A 90 mm sphere.
        assert_err(
            &one_object("shape = \"sphere\"\nradius_m = 0.045\nmaterial = \"abs_printed\""),
            "parts",
        );
        // Two overlapping boxes.
        let overlap =
            format!("{GOOD_BOX}\n[[objects.parts]]\n{GOOD_BOX}\nposition_m = [0.0, 0.0, 0.1]");
        let m = assert_err(&one_object(&overlap), "parts");
        assert!(m.contains("overlap"), "{m}");
        // The same boxes exactly touching are fine.
        let touching =
            format!("{GOOD_BOX}\n[[objects.parts]]\n{GOOD_BOX}\nposition_m = [0.0, 0.0, 0.12]");
        let mut t = one_object(&touching);
        t = t.replace("0.06]", "0.03]").replace("0.12]", "0.06]");
        assert!(lib(&t).is_ok(), "{:?}", lib(&t).err());
        assert_err(
            "[materials.x]\ndensity_kg_m3 = 1.0\nfriction = 1.0\n",
            "objects",
        );
        let m = match lib("[[objects]\nname = 1") {
            Err(e @ ObjectError::Syntax { .. }) => e.to_string(),
            other => panic!("expected a syntax error, got {other:?}"),
        };
        assert!(
            m.contains(LABEL) && m.contains(":1:") && !m.contains('\n'),
            "{m}"
        );
    }

    fn doc_path() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/objects.md")
    }

    const TABLE_BEGIN: &str = "<!-- BEGIN builtin-objects (generated: cargo test -p tossnet-sim -- --ignored regenerate_objects_doc_table) -->\n";
    const TABLE_END: &str = "<!-- END builtin-objects -->";

    #[test]
    fn docs_table_and_example_are_current() {
        let doc = std::fs::read_to_string(doc_path()).expect("docs/objects.md must exist");
        let start = doc.find(TABLE_BEGIN).expect("table begin marker") + TABLE_BEGIN.len();
        let end = doc.find(TABLE_END).expect("table end marker");
        assert_eq!(
            &doc[start..end],
            ObjectLibrary::builtin().markdown_table(),
            "docs/objects.md table is stale: run `cargo test -p tossnet-sim -- --ignored regenerate_objects_doc_table`"
        );
        // The documented example must load as written.
        let ex_start = doc.find("```toml\n").expect("example block") + "```toml\n".len();
        let ex_end = ex_start + doc[ex_start..].find("```").expect("end of example");
        let l = ObjectLibrary::from_toml_str(&doc[ex_start..ex_end], "docs example").unwrap();
        assert!(!l.objects.is_empty());
    }

    #[test]
    #[ignore = "rewrites docs/objects.md"]
    fn regenerate_objects_doc_table() {
        let path = doc_path();
        let doc = std::fs::read_to_string(&path).unwrap();
        let start = doc.find(TABLE_BEGIN).unwrap() + TABLE_BEGIN.len();
        let end = doc.find(TABLE_END).unwrap();
        let new = format!(
            "{}{}{}",
            &doc[..start],
            ObjectLibrary::builtin().markdown_table(),
            &doc[end..]
        );
        std::fs::write(&path, new).unwrap();
    }
}
