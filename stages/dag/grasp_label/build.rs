//! Gives this package's tests (the physics tests run MuJoCo) an rpath to libmujoco; the one
//! implementation is `langshape-mujoco-rpath`.

fn main() {
    langshape_mujoco_rpath::emit();
}
