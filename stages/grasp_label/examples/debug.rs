//! scratch
#![allow(clippy::unwrap_used)]
use langshape_geometry::Mesh;
use langshape_grasp_label::*;
use nalgebra::*;
fn cube(h: f32) -> Mesh {
    let v = vec![
        [-h, -h, -h],
        [h, -h, -h],
        [h, h, -h],
        [-h, h, -h],
        [-h, -h, h],
        [h, -h, h],
        [h, h, h],
        [-h, h, h],
    ];
    let t = vec![
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [2, 3, 7],
        [2, 7, 6],
        [1, 2, 6],
        [1, 6, 5],
        [0, 4, 7],
        [0, 7, 3],
    ];
    Mesh::new(v, t)
}
fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let mut p = LabelParams::default();
    p.density_kg_m3 = args[0];
    let d = decompose(&cube(0.025), &p.vhacd).unwrap();
    let s = TrialScene::new(
        &d,
        &langshape_geometry::gripper::GripperConfig::default(),
        &p,
    )
    .unwrap();
    let mut data = s.make_data().unwrap();
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
        -Vector3::y(),
        Vector3::x(),
        Vector3::z(),
    ]));
    let g = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, args[1]),
        UnitQuaternion::from_rotation_matrix(&r),
    );
    let o = s.run_trial(&mut data, &g, 0.07);
    println!("mass {} {:?}", s.mass_kg, o);
}
