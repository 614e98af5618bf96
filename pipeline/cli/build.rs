//! Gives the `langshape` binary and this package's tests (the e2e suites) an rpath to
//! libmujoco, which the grasp-label stage links; the one implementation is
//! `langshape-mujoco-rpath`.

fn main() {
    langshape_mujoco_rpath::emit();
}
