//! The MJCF model of one labelling scene: the object (one mesh geom per convex piece, the mass
//! the caller gives, friction) and the default parallel-jaw gripper built from the same
//! [`GripperConfig::boxes`] as the sampler's collision model, or a user's MJCF gripper attached
//! under the palm by MuJoCo's MJCF `<attach>`. Compiled once per object; every trial runs on
//! its own `MjData`.
//!
//! World frame = object frame (metres); gravity along -y, or, in a scene built `on_table`
//! (the benchmark's trials of a view's grasps), against the normal of the placement's table
//! plane, which the object rests on. The palm is a free body with gravity compensation,
//! welded to a mocap target, so it moves with real velocities (a teleported mocap palm has zero
//! velocity and the fingers slide off); its body frame is the grasp frame (x approach, y
//! closing axis, origin between the pads).

use std::fmt::Write as _;

use langshape_geometry::gripper::{GripperBox, GripperConfig};
use mujoco_rs::prelude::*;
use parry3d::mass_properties::MassProperties;
use parry3d::math::Vector;

use crate::decompose::Decomposition;
use crate::error::LabelError;
use crate::params::LabelParams;
use crate::user_gripper::UserGripper;

/// Names of the attached user gripper's elements get this prefix.
const USER_PREFIX: &str = "user_";

/// Contact groups: gripper geoms collide only with object geoms (never with each other: the
/// fingers may meet when they close on nothing).
const GRIPPER_CONTYPE: u32 = 1;
const OBJECT_CONTYPE: u32 = 2;
/// Mass of the palm; gravity-compensated, so it only sets inertia.
const PALM_MASS_KG: f64 = 0.5;
/// Lightest finger (gravity-compensated: it only sets the linkage's inertia).
const MIN_FINGER_MASS_KG: f64 = 0.05;
/// The jaw is the 2F-85's controller: one position servo on the gap tendon (the sum of the two
/// coupled finger joints) whose target closes at the closing speed, its force clamped at the
/// grip force F. A pad stopped by the object falls behind the target by more than
/// [`JAW_SATURATION_M`] within F / (kp v) (30 ms at the defaults), and from then on the servo
/// pushes each pad with exactly F, at any width (MuJoCo clamps to `forcerange`).
pub(crate) const JAW_SATURATION_M: f64 = 0.003;

/// The jaw servo's gain, N/m: the force saturates [`JAW_SATURATION_M`] behind the target.
pub(crate) fn jaw_kp_n_m(gripper: &GripperConfig) -> f64 {
    gripper.grip_force_n / JAW_SATURATION_M
}

/// Each finger's mass: the linkage's inertia, at least [`MIN_FINGER_MASS_KG`], and heavy
/// enough that the servo's explicit stiffness stays stable at the trial's time step
/// (kp dt^2 / m_gap <= 1 with m_gap = m / 2 the gap tendon's inertia).
fn finger_mass_kg(gripper: &GripperConfig, params: &LabelParams) -> f64 {
    let dt = params.trial.timestep_s;
    (2.0 * jaw_kp_n_m(gripper) * dt * dt).max(MIN_FINGER_MASS_KG)
}

/// Smallest object mass: a near-zero-volume (open, sheet-like) mesh would otherwise be
/// weightless and every grasp would trivially hold it.
pub const MIN_OBJECT_MASS_KG: f64 = 0.005;

/// How the hand closes.
#[derive(Debug, Clone)]
pub(crate) enum Hand {
    /// The default jaw: two slide joints coupled to mirror each other, closed by one position
    /// servo on their sum (the gap) whose target moves at the closing speed and whose force is
    /// clamped at the grip force; the fingers are placed at each grasp's sampled opening.
    Jaw {
        finger_qpos: [usize; 2],
        act: usize,
        grip_force_n: f64,
        closing_speed_m_s: f64,
    },
    /// A user MJCF gripper: one closing actuator between two fixed controls.
    User {
        act: usize,
        ctrl_open: f64,
        ctrl_closed: f64,
    },
}

/// Indices into the compiled model that the trial reads and writes.
#[derive(Debug, Clone)]
pub(crate) struct SceneIds {
    pub palm_body: usize,
    pub object_body: usize,
    pub palm_qpos: usize,
    pub object_dof: usize,
    /// The left and right finger bodies (a user gripper's adapter `finger_bodies`).
    pub finger_body: [usize; 2],
    /// Per body: 1 or 2 when it is the left or right finger body or below it (a user pad may
    /// be a child body of the finger), else 0; a contact of such a body with the object is
    /// that finger's.
    pub finger_of_body: Vec<u8>,
    /// Object geoms are a contiguous id range; every other geom belongs to the gripper.
    pub object_geoms: std::ops::Range<usize>,
    pub hand: Hand,
}

/// The compiled scene of one object.
pub struct TrialScene {
    pub(crate) model: MjModel,
    pub(crate) ids: SceneIds,
    pub(crate) gripper: GripperConfig,
    pub(crate) params: LabelParams,
    /// The object's mass as simulated (the one given, floored at [`MIN_OBJECT_MASS_KG`]).
    pub mass_kg: f64,
    /// Convex pieces of the object, one mesh geom each.
    pub pieces: usize,
    /// Up in the object frame: against gravity, the lift direction (+y without a table).
    pub(crate) up: nalgebra::Vector3<f64>,
    /// The table plane's geom, when the scene has one.
    pub(crate) table_geom: Option<usize>,
    /// A user gripper's measured jaw: where its pads travel while it closes.
    pub(crate) user_measured: Option<crate::measure::MeasuredGripper>,
}

/// A table under the object (a placement's support plane), in the object frame: its unit
/// normal points up (gravity is against it, the lift along it) and `point_m` lies on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TablePlane {
    /// Normal of the table, pointing away from it (unit once the scene is built).
    pub up: [f64; 3],
    /// A point on the table, metres.
    pub point_m: [f64; 3],
}

impl TablePlane {
    /// The table world z = 0 of a placement, seen from the object: `object_from_world`'s
    /// image of the world origin and of world +z.
    pub fn from_world_from_object(world_from_object: &langshape_geometry::Pose) -> Self {
        let object_from_world = world_from_object.inverse();
        let up = object_from_world.rotation * nalgebra::Vector3::z();
        let p = object_from_world.translation.vector;
        Self {
            up: [up.x, up.y, up.z],
            point_m: [p.x, p.y, p.z],
        }
    }
}

fn fmt_v(v: [f64; 3]) -> String {
    format!("{:.6} {:.6} {:.6}", v[0], v[1], v[2])
}

/// Object body mass properties: hull geometry for the centre of mass and inertia shape,
/// scaled to `mass_kg`; the pieces' bounding box when the hulls give no usable inertia.
fn object_inertial(d: &Decomposition, mass_kg: f64) -> ([f64; 3], [f64; 4], [f64; 3]) {
    let mut total: Option<MassProperties> = None;
    for p in &d.pieces {
        let verts: Vec<Vector> = p
            .vertices_m
            .iter()
            .map(|v| Vector::new(v[0], v[1], v[2]))
            .collect();
        let mp = MassProperties::from_convex_polyhedron(1.0, &verts, &p.triangles);
        if !mp.mass().is_finite() || mp.mass() <= 0.0 {
            continue;
        }
        total = Some(match total {
            Some(t) => t + mp,
            None => mp,
        });
    }
    // Floor the inertia: a needle-like object must not make MuJoCo's solver stiff (nor fall
    // under mjMINVAL).
    let floor = mass_kg * 1e-6;
    if let Some(t) = total {
        let scale = mass_kg / t.mass() as f64;
        let c = t.local_com;
        let q = t.principal_inertia_local_frame;
        let i = t.principal_inertia();
        let inertia = [i.x as f64 * scale, i.y as f64 * scale, i.z as f64 * scale];
        let com = [c.x as f64, c.y as f64, c.z as f64];
        let quat = [q.w as f64, q.x as f64, q.y as f64, q.z as f64];
        if inertia
            .iter()
            .chain(&com)
            .chain(&quat)
            .all(|v| v.is_finite())
        {
            return (com, quat, inertia.map(|v| v.max(floor)));
        }
    }
    let bb = langshape_geometry::Aabb3::from_points(
        d.pieces
            .iter()
            .flat_map(|p| p.vertices_m.iter())
            .map(|v| [v[0] as f64, v[1] as f64, v[2] as f64]),
    );
    let [ex, ey, ez] = bb.extents();
    let k = mass_kg / 12.0;
    (
        bb.center(),
        [1.0, 0.0, 0.0, 0.0],
        [
            (k * (ey * ey + ez * ez)).max(floor),
            (k * (ex * ex + ez * ez)).max(floor),
            (k * (ex * ex + ey * ey)).max(floor),
        ],
    )
}

/// MJCF of the scene with the default gripper (exposed for debugging and tests).
pub fn scene_xml(
    d: &Decomposition,
    mass_kg: f64,
    gripper: &GripperConfig,
    params: &LabelParams,
) -> Result<(String, f64), LabelError> {
    scene_xml_with(d, mass_kg, gripper, params, None, None)
}

/// Where a user gripper goes: its MJCF file (absolute), the body to attach and the pose of
/// the attachment frame in the palm (= grasp) frame.
struct UserAttach {
    mjcf_abs: String,
    base_body: String,
    palm_from_frame: langshape_geometry::Pose,
}

/// Escapes a value for a double-quoted XML attribute (a file path may hold `&` or `"`).
fn xml_attr(v: &str) -> String {
    v.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The scene's MJCF: the default jaw on the palm, or (with `user`) MuJoCo's own MJCF
/// `<attach>` of the user's gripper model under the palm. The text attach is used instead of
/// mujoco-rs's `MjSpec` attach because MuJoCo resolves the child file's `meshdir`, default
/// classes, contact excludes, tendons and equalities itself, relative to that file.
fn scene_xml_with(
    d: &Decomposition,
    mass_kg: f64,
    gripper: &GripperConfig,
    params: &LabelParams,
    user: Option<&UserAttach>,
    table: Option<&TablePlane>,
) -> Result<(String, f64), LabelError> {
    let mass_kg = floored_mass(mass_kg);
    let mut x = String::with_capacity(64 * 1024);
    write_header_and_assets(&mut x, d, params, user, table);
    x.push_str("</asset>\n<worldbody>\n<body name=\"target\" mocap=\"true\"/>\n");
    write_palm(&mut x, gripper, params, user);
    if let Some(tp) = table {
        write_table(&mut x, params, tp);
    }
    write_object_body(&mut x, d, params, mass_kg);
    x.push_str("</body>\n</worldbody>\n");
    // Weld the palm to the target at the identity relative pose (both start at the origin).
    x.push_str("<equality><weld body1=\"target\" body2=\"palm\" solref=\"0.01 1\"/>\n");
    if user.is_none() {
        // One coupled linkage: the right finger mirrors the left (q_right = q_left).
        x.push_str(
            "<joint joint1=\"right\" joint2=\"left\" solref=\"0.004 1\"/>\n</equality>\n\
             <tendon><fixed name=\"gap\"><joint joint=\"left\" coef=\"1\"/>\
             <joint joint=\"right\" coef=\"1\"/></fixed></tendon>\n<actuator>\n",
        );
        write_jaw_actuator(&mut x, gripper, params);
    } else {
        x.push_str("</equality>\n<actuator>\n");
    }
    x.push_str("</actuator>\n</mujoco>\n");
    Ok((x, mass_kg))
}

/// Appends formatted text to the MJCF being built (writing to a `String` cannot fail).
fn put(x: &mut String, s: std::fmt::Arguments) {
    let _ = x.write_fmt(s);
}

/// Mesh volume x density, floored at [`MIN_OBJECT_MASS_KG`] (also when not finite): the
/// mass of an object no one recorded a mass for (tests, probes).
pub fn mass_from_density(d: &Decomposition, density_kg_m3: f64) -> f64 {
    floored_mass(d.mesh_volume_m3 * density_kg_m3)
}

/// A usable body mass: finite, at least [`MIN_OBJECT_MASS_KG`].
fn floored_mass(mass_kg: f64) -> f64 {
    if mass_kg.is_finite() {
        mass_kg.max(MIN_OBJECT_MASS_KG)
    } else {
        MIN_OBJECT_MASS_KG
    }
}

/// The `<mujoco>` header (compiler, options with gravity, contact defaults) and the assets:
/// the user's gripper model when there is one and one mesh per convex piece. Leaves
/// `<asset>` open.
fn write_header_and_assets(
    x: &mut String,
    d: &Decomposition,
    params: &LabelParams,
    user: Option<&UserAttach>,
    table: Option<&TablePlane>,
) {
    let t = &params.trial;
    // Without a table the text is the labelling scene's, byte for byte (gravity -y).
    let gravity = match table {
        None => "0 -9.81 0".to_owned(),
        Some(tp) => {
            let u = nalgebra::Vector3::from(tp.up).normalize() * -9.81;
            fmt_v([u.x, u.y, u.z])
        }
    };
    put(
        x,
        format_args!(
            "<mujoco model=\"grasp_trial\">\n<compiler angle=\"radian\" autolimits=\"true\"/>\n\
             <option timestep=\"{}\" gravity=\"{gravity}\" integrator=\"implicitfast\" cone=\"elliptic\" \
             impratio=\"{}\" noslip_iterations=\"{}\">\
             <flag multiccd=\"{}\"/></option>\n\
             <default><geom solref=\"0.004 1\" solimp=\"0.95 0.99 0.001\"/></default>\n<asset>\n",
            t.timestep_s,
            t.impratio,
            t.noslip_iterations,
            if t.multi_point_contacts {
                "enable"
            } else {
                "disable"
            }
        ),
    );
    if let Some(u) = user {
        put(
            x,
            format_args!(
                "<model name=\"user_gripper\" file=\"{}\"/>\n",
                xml_attr(&u.mjcf_abs)
            ),
        );
    }
    for (k, p) in d.pieces.iter().enumerate() {
        put(
            x,
            format_args!(
                "<mesh name=\"piece{k}\" maxhullvert=\"{}\" inertia=\"convex\" vertex=\"",
                params.vhacd.max_hull_vertices
            ),
        );
        for v in &p.vertices_m {
            put(x, format_args!("{} {} {} ", v[0], v[1], v[2]));
        }
        x.push_str("\"/>\n");
    }
}

/// The box's centre in the grasp (palm) frame.
fn box_pos(b: &GripperBox) -> [f64; 3] {
    let v = b.grasp_from_box.translation.vector;
    [v.x, v.y, v.z]
}

/// One gripper box geom, at its place in the palm frame or (`at_origin`, for a finger body
/// placed there) at its body's origin; it collides with the object only.
fn geom_box(
    x: &mut String,
    params: &LabelParams,
    name: &str,
    b: &GripperBox,
    at_origin: bool,
    mass: f64,
) {
    let p = if at_origin { [0.0; 3] } else { box_pos(b) };
    put(
        x,
        format_args!(
            "<geom name=\"{name}\" type=\"box\" size=\"{}\" pos=\"{}\" mass=\"{mass}\" \
             contype=\"{GRIPPER_CONTYPE}\" conaffinity=\"{OBJECT_CONTYPE}\" {}/>\n",
            fmt_v(b.half_extents_m),
            fmt_v(p),
            contact_attrs(params)
        ),
    );
}

/// Every geom's contact dimension and friction: sliding friction with the torsion of the
/// contact points' lever arms alone (condim 3), or with an extra torsional coefficient
/// (condim 4) when `trial.torsional_friction_m` asks for one.
fn contact_attrs(params: &LabelParams) -> String {
    let mu = params.friction;
    let tor = params.trial.torsional_friction_m;
    let condim = if tor > 0.0 { 4 } else { 3 };
    format!("condim=\"{condim}\" friction=\"{mu} {tor} 0.0001\"")
}

/// The free, gravity-compensated palm body with the default jaw (palm box and two slide
/// fingers) or the user's gripper attached under it.
fn write_palm(
    x: &mut String,
    gripper: &GripperConfig,
    params: &LabelParams,
    user: Option<&UserAttach>,
) {
    let [left, right, palm] = gripper.boxes(gripper.max_opening_m);
    x.push_str("<body name=\"palm\" gravcomp=\"1\">\n<freejoint name=\"palm_free\"/>\n");
    let travel = 0.5 * gripper.max_opening_m;
    if let Some(u) = user {
        put(
            x,
            format_args!(
                "<inertial pos=\"0 0 0\" mass=\"{PALM_MASS_KG}\" diaginertia=\"1e-3 1e-3 1e-3\"/>\n"
            ),
        );
        let t = u.palm_from_frame.translation.vector;
        let q = u.palm_from_frame.rotation;
        put(
            x,
            format_args!(
                "<frame pos=\"{}\" quat=\"{} {} {} {}\">\n\
                 <attach model=\"user_gripper\" body=\"{}\" prefix=\"{USER_PREFIX}\"/>\n</frame>\n",
                fmt_v([t.x, t.y, t.z]),
                q.w,
                q.i,
                q.j,
                q.k,
                xml_attr(&u.base_body)
            ),
        );
    } else {
        geom_box(x, params, "palm", &palm, false, PALM_MASS_KG);
        for (name, b, axis) in [("left", &left, "0 1 0"), ("right", &right, "0 -1 0")] {
            put(
                x,
                format_args!(
                    "<body name=\"finger_{name}\" pos=\"{}\" gravcomp=\"1\">\n\
                     <joint name=\"{name}\" type=\"slide\" axis=\"{axis}\" range=\"0 {travel}\" \
                     damping=\"0.5\"/>\n",
                    fmt_v(box_pos(b))
                ),
            );
            let mass = finger_mass_kg(gripper, params);
            geom_box(x, params, &format!("pad_{name}"), b, true, mass);
            x.push_str("</body>\n");
        }
    }
    x.push_str("</body>\n");
}

/// The table plane; it collides with the object and the gripper alike (it is in both groups).
fn write_table(x: &mut String, params: &LabelParams, tp: &TablePlane) {
    put(
        x,
        format_args!(
            "<geom name=\"table\" type=\"plane\" size=\"0 0 1\" pos=\"{}\" zaxis=\"{}\" \
             contype=\"{OBJECT_CONTYPE}\" conaffinity=\"{}\" {}/>\n",
            fmt_v(tp.point_m),
            fmt_v(tp.up),
            GRIPPER_CONTYPE | OBJECT_CONTYPE,
            contact_attrs(params)
        ),
    );
}

/// The free object body: its inertial (see [`object_inertial`]) and one mesh geom per piece,
/// which collide with the gripper only. Leaves the body open.
fn write_object_body(x: &mut String, d: &Decomposition, params: &LabelParams, mass_kg: f64) {
    let contact = contact_attrs(params);
    let (com, quat, inertia) = object_inertial(d, mass_kg);
    put(
        x,
        format_args!(
            "<body name=\"object\">\n<freejoint name=\"object_free\"/>\n\
             <inertial pos=\"{}\" quat=\"{} {} {} {}\" mass=\"{mass_kg:e}\" diaginertia=\"{:e} {:e} {:e}\"/>\n",
            fmt_v(com),
            quat[0],
            quat[1],
            quat[2],
            quat[3],
            inertia[0],
            inertia[1],
            inertia[2]
        ),
    );
    for k in 0..d.pieces.len() {
        put(
            x,
            format_args!(
                "<geom name=\"piece{k}\" type=\"mesh\" mesh=\"piece{k}\" contype=\"{OBJECT_CONTYPE}\" \
                 conaffinity=\"{GRIPPER_CONTYPE}\" {contact}/>\n"
            ),
        );
    }
}

/// The default jaw's closing servo on the gap tendon (the sum of the two finger joints, so its
/// tension pushes each pad with that force): critically damped for the gap's inertia, its
/// force clamped at the grip force, its control the gap tendon's target length.
fn write_jaw_actuator(x: &mut String, gripper: &GripperConfig, params: &LabelParams) {
    let f = gripper.grip_force_n;
    let kp = jaw_kp_n_m(gripper);
    let kv = 2.0 * (kp * 0.5 * finger_mass_kg(gripper, params)).sqrt();
    let top = jaw_target_cap_m(gripper);
    put(
        x,
        format_args!(
            "<position name=\"jaw\" tendon=\"gap\" kp=\"{kp}\" kv=\"{kv}\" ctrlrange=\"0 {top}\" \
             forcerange=\"-{f} {f}\"/>\n"
        ),
    );
}

/// The servo's target once closed: the gap tendon at full closure (the max opening) and twice
/// the saturation distance beyond, so a jaw that closed on nothing still pushes at F.
pub(crate) fn jaw_target_cap_m(gripper: &GripperConfig) -> f64 {
    gripper.max_opening_m + 2.0 * JAW_SATURATION_M
}

fn model_geom(model: &MjModel, name: &str) -> Option<usize> {
    model.name_to_id(MjtObjBase::mjOBJ_GEOM, name)
}

fn id_of(model: &MjModel, kind: MjtObjBase, name: &str) -> Result<usize, LabelError> {
    model
        .name_to_id(kind, name)
        .ok_or_else(|| LabelError::Compile(format!("the scene has no `{name}`")))
}

/// Ids every scene has: palm, object and its geoms.
fn common_ids(
    model: &MjModel,
    pieces: usize,
) -> Result<(usize, usize, usize, usize, std::ops::Range<usize>), LabelError> {
    let body = |n| id_of(model, MjtObjBase::mjOBJ_BODY, n);
    let joint = |n| id_of(model, MjtObjBase::mjOBJ_JOINT, n);
    let (pj, oj) = (joint("palm_free")?, joint("object_free")?);
    let first = id_of(model, MjtObjBase::mjOBJ_GEOM, "piece0")?;
    let object_body = body("object")?;
    let range = first..first + pieces;
    // The trial tells gripper from object geoms by this range.
    if range
        .clone()
        .any(|g| model.geom_bodyid().get(g).map(|&b| b as usize) != Some(object_body))
    {
        return Err(LabelError::Compile(
            "object geoms are not contiguous".into(),
        ));
    }
    Ok((
        body("palm")?,
        object_body,
        model.jnt_qposadr()[pj] as usize,
        model.jnt_dofadr()[oj] as usize,
        range,
    ))
}

impl TrialScene {
    /// Compiles the scene of one object of `mass_kg` (its centre of mass and inertia from the
    /// convex pieces at uniform density): the default gripper, or `params.user_gripper`.
    pub fn new(
        d: &Decomposition,
        mass_kg: f64,
        gripper: &GripperConfig,
        params: &LabelParams,
    ) -> Result<Self, LabelError> {
        Self::build(d, mass_kg, gripper, params, None)
    }

    /// The scene with a table plane under the object (a placement's, for trials of grasps
    /// detected in that placement's views): gravity against `table.up`, the lift along it,
    /// and the object can no longer be pushed through the support it stood on.
    pub fn on_table(
        d: &Decomposition,
        mass_kg: f64,
        gripper: &GripperConfig,
        params: &LabelParams,
        table: &TablePlane,
    ) -> Result<Self, LabelError> {
        let n = nalgebra::Vector3::from(table.up).norm();
        if !(n.is_finite() && n > 1e-9 && table.point_m.iter().all(|v| v.is_finite())) {
            return Err(LabelError::Param {
                field: "table",
                problem: format!("not a plane: up {:?}, point {:?}", table.up, table.point_m),
            });
        }
        let table = TablePlane {
            up: (nalgebra::Vector3::from(table.up) / n).into(),
            point_m: table.point_m,
        };
        Self::build(d, mass_kg, gripper, params, Some(&table))
    }

    fn build(
        d: &Decomposition,
        mass_kg: f64,
        gripper: &GripperConfig,
        params: &LabelParams,
        table: Option<&TablePlane>,
    ) -> Result<Self, LabelError> {
        gripper.validate().map_err(|e| LabelError::Param {
            field: "gripper",
            problem: e.to_string(),
        })?;
        if let Some(user) = &params.user_gripper {
            return Self::new_user(d, mass_kg, gripper, params, user, table);
        }
        let (xml, mass_kg) = scene_xml_with(d, mass_kg, gripper, params, None, table)?;
        let model =
            MjModel::from_xml_string(&xml).map_err(|e| LabelError::Compile(format!("{e:?}")))?;
        let (palm_body, object_body, palm_qpos, object_dof, object_geoms) =
            common_ids(&model, d.pieces.len())?;
        let body = |n| id_of(&model, MjtObjBase::mjOBJ_BODY, n);
        let joint = |n| id_of(&model, MjtObjBase::mjOBJ_JOINT, n);
        let act = |n| id_of(&model, MjtObjBase::mjOBJ_ACTUATOR, n);
        let qadr = |j: usize| model.jnt_qposadr()[j] as usize;
        let finger_body = [body("finger_left")?, body("finger_right")?];
        let finger_of_body = (0..model.body_parentid().len())
            .map(|b| {
                if b == finger_body[0] {
                    1
                } else if b == finger_body[1] {
                    2
                } else {
                    0
                }
            })
            .collect();
        let ids = SceneIds {
            palm_body,
            object_body,
            palm_qpos,
            object_dof,
            finger_body,
            finger_of_body,
            object_geoms,
            hand: Hand::Jaw {
                finger_qpos: [qadr(joint("left")?), qadr(joint("right")?)],
                act: act("jaw")?,
                grip_force_n: gripper.grip_force_n,
                closing_speed_m_s: gripper.closing_speed_m_s,
            },
        };
        let table_geom = table.and_then(|_| model_geom(&model, "table"));
        Ok(Self {
            model,
            ids,
            gripper: gripper.clone(),
            params: params.clone(),
            mass_kg,
            pieces: d.pieces.len(),
            up: table.map_or(nalgebra::Vector3::y(), |t| nalgebra::Vector3::from(t.up)),
            table_geom,
            user_measured: None,
        })
    }

    /// The scene with a user MJCF gripper attached under the welded palm, its tool-centre
    /// point (the adapter's `tcp_offset_m` / `tcp_quat_wxyz` in the base body's frame) at the
    /// palm origin with the grasp frame's axes.
    fn new_user(
        d: &Decomposition,
        mass_kg: f64,
        gripper: &GripperConfig,
        params: &LabelParams,
        user: &UserGripper,
        table: Option<&TablePlane>,
    ) -> Result<Self, LabelError> {
        // Checks the file and the adapter first, so errors name the file and the element.
        let (hand, checked) = user.load()?;
        let user_err = |element: &str, problem: String| LabelError::UserGripper {
            path: user.mjcf.clone(),
            element: element.into(),
            problem,
        };
        let mjcf_abs = std::fs::canonicalize(&user.mjcf)
            .map_err(|e| user_err("mjcf", format!("cannot resolve the path: {e}")))?;
        let mjcf_abs = mjcf_abs
            .to_str()
            .ok_or_else(|| user_err("mjcf", "the path is not UTF-8".into()))?
            .to_owned();
        // MuJoCo's attach keeps the base body's offset from its parent in its own file, so the
        // attachment frame undoes it: the base body then sits at `grasp_from_base` exactly.
        let [px, py, pz] = hand.body_pos()[checked.base_body];
        let [qw, qx, qy, qz] = hand.body_quat()[checked.base_body];
        let parent_from_base = nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(px, py, pz),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qw, qx, qy, qz)),
        );
        let attach = UserAttach {
            mjcf_abs,
            base_body: user.base_body.clone(),
            palm_from_frame: user.base_from_grasp().inverse() * parent_from_base.inverse(),
        };
        let (xml, mass_kg) = scene_xml_with(d, mass_kg, gripper, params, Some(&attach), table)?;
        let mut model = MjModel::from_xml_string(&xml).map_err(|e| {
            user_err(
                "mjcf",
                format!("the scene with this gripper does not compile: {e:?}"),
            )
        })?;
        let (palm_body, object_body, palm_qpos, object_dof, object_geoms) =
            common_ids(&model, d.pieces.len())?;
        // The attached bodies carry no `gravcomp` (MJCF cannot set it on another file's bodies):
        // like the default jaw's fingers, the hand is carried by the arm (the weld), so its own
        // weight must not pull the fingers. The palm has gravcomp, so MuJoCo's gravcomp pass runs.
        let parents: Vec<usize> = model.body_parentid().iter().map(|&p| p as usize).collect();
        let in_subtree = |mut b: usize, root: usize| loop {
            if b == root {
                break true;
            }
            if b == 0 {
                break false;
            }
            b = parents[b];
        };
        for b in 0..parents.len() {
            if in_subtree(b, palm_body) {
                model.body_gravcomp_mut()[b] = 1.0;
            }
        }
        let named = |kind, what: &str, name: &str| {
            model
                .name_to_id(kind, &format!("{USER_PREFIX}{name}"))
                .ok_or_else(|| {
                    user_err(
                        &format!("{what} `{name}`"),
                        "missing after attaching the gripper (is it under `base_body`?)".into(),
                    )
                })
        };
        let finger_body = [
            named(MjtObjBase::mjOBJ_BODY, "body", &user.finger_bodies[0])?,
            named(MjtObjBase::mjOBJ_BODY, "body", &user.finger_bodies[1])?,
        ];
        let act = named(MjtObjBase::mjOBJ_ACTUATOR, "actuator", &user.close_actuator)?;
        let finger_of_body = (0..parents.len())
            .map(|b| {
                if in_subtree(b, finger_body[0]) {
                    1
                } else if in_subtree(b, finger_body[1]) {
                    2
                } else {
                    0
                }
            })
            .collect();
        let ids = SceneIds {
            palm_body,
            object_body,
            palm_qpos,
            object_dof,
            finger_body,
            finger_of_body,
            object_geoms,
            hand: Hand::User {
                act,
                ctrl_open: user.ctrl_open,
                ctrl_closed: user.ctrl_closed,
            },
        };
        let table_geom = table.and_then(|_| model_geom(&model, "table"));
        Ok(Self {
            model,
            ids,
            gripper: gripper.clone(),
            params: params.clone(),
            mass_kg,
            pieces: d.pieces.len(),
            up: table.map_or(nalgebra::Vector3::y(), |t| nalgebra::Vector3::from(t.up)),
            table_geom,
            user_measured: Some(user.measurement()?),
        })
    }

    /// A fresh simulation state for one worker (reused across that worker's trials).
    pub fn make_data(&self) -> Result<MjData<&MjModel>, LabelError> {
        self.model
            .try_make_data()
            .map_err(|e| LabelError::Data(format!("{e:?}")))
    }

    /// The compiled MuJoCo model.
    pub fn model(&self) -> &MjModel {
        &self.model
    }
}
