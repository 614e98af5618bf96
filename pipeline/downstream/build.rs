//! Gives this package's unit tests an rpath to libmujoco, which the grasp-label stage links;
//! the one implementation is `langshape-mujoco-rpath`.

fn main() {
    langshape_mujoco_rpath::emit();
}
