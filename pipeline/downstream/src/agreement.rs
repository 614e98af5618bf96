//! Second setups for a build's grasp labels: the same grasps re-executed in MuJoCo by another
//! protocol, and how far the two labels agree (Cohen's kappa). `table`: the object stands on a
//! table at its lowest point, gravity and lift as in the labels (the table holds it up until
//! the lift, instead of the labels' support force), for the grasps whose open hand and
//! approach clear the table; `gripper`: a user MJCF gripper (the Menagerie Robotiq 2F-85)
//! closes on the same grasps with its own actuator, instead of the default jaw.

use anyhow::Context;
use anyhow::Result;
use langshape_geometry::Pose;
use langshape_geometry::pose_from_row_major;
use langshape_grasp_label::{
    Decomposition, LabelError, LabelParams, TablePlane, TrialScene, UserGripper, clear_grasps_with,
};
use langshape_schema::ObjectRecord;
use langshape_schema::grasp_labels::GraspLabelRecord;
use langshape_schema::grasps::GraspRecord;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The second setup.
#[derive(Debug, Clone)]
pub enum Setup {
    /// On a table under the object's lowest point (the labels' up, +y).
    Table,
    /// A user MJCF gripper.
    Gripper(UserGripper),
}

/// Agreement of one group of grasps (all, or a category).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Agreement {
    /// The group's name (`all` or a category).
    pub name: String,
    /// Grasps executed in both setups.
    pub grasps: u64,
    /// Success share of the build's nominal labels on these grasps.
    pub build_success: f64,
    /// Success share of the second setup.
    pub second_success: f64,
    /// Share labelled alike.
    pub agreement: f64,
    /// Cohen's kappa; null when it is undefined (both setups constant and equal).
    pub kappa: Option<f64>,
}

/// The report of `langshape label-agreement`.
#[derive(Debug, Clone, Serialize)]
pub struct AgreementReport {
    /// `table` or `gripper`.
    pub setup: String,
    /// Grasps whose open hand or approach would pass through the table (table setup only;
    /// not executed).
    pub unreachable: u64,
    /// Objects whose second scene failed to compile, with the reason.
    pub skipped_objects: Vec<(String, String)>,
    /// Over every executed grasp, then per category.
    pub groups: Vec<Agreement>,
}

/// Share alike and Cohen's kappa of paired labels.
pub fn kappa(pairs: &[(bool, bool)]) -> (f64, Option<f64>) {
    let n = pairs.len() as f64;
    if pairs.is_empty() {
        return (0.0, None);
    }
    let alike = pairs.iter().filter(|(a, b)| a == b).count() as f64 / n;
    let pa = pairs.iter().filter(|(a, _)| *a).count() as f64 / n;
    let pb = pairs.iter().filter(|(_, b)| *b).count() as f64 / n;
    let expected = pa * pb + (1.0 - pa) * (1.0 - pb);
    let k = (expected < 1.0).then(|| (alike - expected) / (1.0 - expected));
    (alike, k)
}

fn group(name: &str, pairs: &[(bool, bool)]) -> Agreement {
    let n = pairs.len();
    let share = |f: &dyn Fn(&(bool, bool)) -> bool| {
        if n == 0 {
            0.0
        } else {
            pairs.iter().filter(|p| f(p)).count() as f64 / n as f64
        }
    };
    let (agreement, kappa) = kappa(pairs);
    Agreement {
        name: name.to_owned(),
        grasps: n as u64,
        build_success: share(&|p| p.0),
        second_success: share(&|p| p.1),
        agreement,
        kappa,
    }
}

/// One object's grasps with their build labels.
struct ObjectJob<'a> {
    rec: &'a ObjectRecord,
    grasps: Vec<(&'a GraspRecord, bool)>,
}

/// Re-executes the grasps of the build at `dir` (the first `per_category` objects of each
/// category, or all) in `setup` and compares each nominal label with the build's.
pub fn label_agreement(
    dir: &Path,
    setup: &Setup,
    per_category: Option<usize>,
) -> Result<AgreementReport> {
    let data = crate::input::open(dir)?;
    let manifest = data.manifest();
    let mut objects: Vec<ObjectRecord> = data.read_where::<ObjectRecord>(|_| true)?;
    objects.sort_by(|a, b| a.object_id.cmp(&b.object_id));
    if let Some(n) = per_category {
        let mut seen: BTreeMap<String, usize> = BTreeMap::new();
        objects.retain(|o| {
            let c = seen.entry(o.category.clone()).or_default();
            *c += 1;
            *c <= n
        });
    }
    let keep: std::collections::BTreeSet<String> =
        objects.iter().map(|o| o.object_id.clone()).collect();
    let grasps = data.read_where::<GraspRecord>(|g| keep.contains(&g.object_id))?;
    let labels: BTreeMap<(String, u8, u32), bool> = data
        .read_where::<GraspLabelRecord>(|l| keep.contains(&l.object_id))?
        .into_iter()
        .map(|l| ((l.object_id, l.part_label, l.grasp_index), l.success))
        .collect();
    let mut jobs: Vec<ObjectJob<'_>> = objects
        .iter()
        .map(|rec| ObjectJob {
            rec,
            grasps: Vec::new(),
        })
        .collect();
    let index: BTreeMap<&str, usize> = objects
        .iter()
        .enumerate()
        .map(|(i, o)| (o.object_id.as_str(), i))
        .collect();
    for g in &grasps {
        let key = (g.object_id.clone(), g.part_label, g.grasp_index);
        if let (Some(&i), Some(&ok)) = (index.get(g.object_id.as_str()), labels.get(&key)) {
            jobs[i].grasps.push((g, ok));
        }
    }
    let meshes = data.meshes()?;
    let mut label = manifest.grasp_label.clone();
    if let Setup::Gripper(u) = setup {
        label.user_gripper = Some(u.clone());
    }
    label
        .validate()
        .context("the second setup's [grasp_label] parameters")?;
    let bar = crate::input::progress_bar(jobs.len() as u64, "objects");
    let results: Vec<ObjectResult> = jobs
        .par_iter()
        .map(|job| {
            let r = run_object(job, setup, &meshes, &label, &manifest.gripper);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let mut all = Vec::new();
    let mut per_cat: BTreeMap<String, Vec<(bool, bool)>> = BTreeMap::new();
    let mut unreachable = 0u64;
    let mut skipped_objects = Vec::new();
    for (job, r) in jobs.iter().zip(results) {
        match r {
            Ok((pairs, missing)) => {
                unreachable += missing;
                per_cat
                    .entry(job.rec.category.clone())
                    .or_default()
                    .extend(&pairs);
                all.extend(pairs);
            }
            Err(e) => skipped_objects.push((job.rec.object_id.clone(), format!("{e:#}"))),
        }
    }
    let mut groups = vec![group("all", &all)];
    groups.extend(per_cat.iter().map(|(c, p)| group(c, p)));
    Ok(AgreementReport {
        setup: match setup {
            Setup::Table => "table",
            Setup::Gripper(_) => "gripper",
        }
        .to_owned(),
        unreachable,
        skipped_objects,
        groups,
    })
}

/// (build label, second label) per executed grasp, and the grasps not executed.
type ObjectResult = Result<(Vec<(bool, bool)>, u64)>;

fn run_object(
    job: &ObjectJob<'_>,
    setup: &Setup,
    meshes: &langshape_dataset::reader::ObjectMeshes,
    label: &LabelParams,
    gripper: &langshape_geometry::gripper::GripperConfig,
) -> ObjectResult {
    let id = &job.rec.object_id;
    let mesh = meshes.mesh(job.rec).map_err(anyhow::Error::msg)?;
    let d = meshes
        .decomposition(&mesh)
        .map_err(|e| anyhow::anyhow!("{id}: convex decomposition: {e}"))?;
    let table = match setup {
        Setup::Table => Some(TablePlane {
            up: [0.0, 1.0, 0.0],
            point_m: [0.0, lowest_y_m(&mesh), 0.0],
        }),
        Setup::Gripper(_) => None,
    };
    let mut rows = Vec::new();
    let mut missing = 0u64;
    for (g, ok) in &job.grasps {
        let pose = pose_from_row_major(&g.object_from_grasp);
        if let Some(t) = &table
            && !clears_table(&pose, g.open_width_m, gripper, label, t.point_m[1])
        {
            missing += 1;
            continue;
        }
        rows.push((pose, g.open_width_m, *ok));
    }
    let compile = |d: &Decomposition| -> Result<TrialScene, LabelError> {
        match &table {
            Some(t) => TrialScene::on_table(d, job.rec.mass_kg, gripper, label, t),
            None => TrialScene::new(d, job.rec.mass_kg, gripper, label),
        }
    };
    let poses: Vec<(Pose, f64)> = rows.iter().map(|(p, w, _)| (*p, *w)).collect();
    let (_, scene, _) = clear_grasps_with(&mesh, d, label, &poses, &compile)
        .with_context(|| format!("{id}: the second setup's MuJoCo scene"))?;
    let mut data = scene
        .make_data()
        .with_context(|| format!("{id}: MuJoCo data"))?;
    let pairs = rows
        .into_iter()
        .map(|(pose, w, ok)| (ok, scene.run_trial(&mut data, &pose, w).success))
        .collect();
    Ok((pairs, missing))
}

/// The mesh's lowest point along the labels' up (+y), metres.
fn lowest_y_m(mesh: &langshape_geometry::Mesh) -> f64 {
    mesh.vertices
        .iter()
        .map(|v| f64::from(v[1]))
        .fold(f64::INFINITY, f64::min)
}

/// Whether the open hand at the grasp, and along its approach from the pre-grasp offset, stays
/// above the table at `table_y_m`.
fn clears_table(
    object_from_grasp: &Pose,
    open_width_m: f64,
    gripper: &langshape_geometry::gripper::GripperConfig,
    label: &LabelParams,
    table_y_m: f64,
) -> bool {
    gripper.boxes(open_width_m).iter().all(|b| {
        b.swept_back(label.trial.pre_grasp_offset_m)
            .corners_grasp()
            .iter()
            .all(|c| (object_from_grasp * c).y >= table_y_m)
    })
}

/// The report as text: one line per group.
pub fn format_report(r: &AgreementReport) -> String {
    let mut s = format!(
        "second setup: {}{}\n{:<12} {:>7} {:>8} {:>8} {:>7} {:>7}\n",
        r.setup,
        if r.setup == "table" {
            format!(
                " ({} grasps whose hand would meet the table, not executed)",
                r.unreachable
            )
        } else {
            String::new()
        },
        "group",
        "grasps",
        "build",
        "second",
        "alike",
        "kappa"
    );
    for g in &r.groups {
        s.push_str(&format!(
            "{:<12} {:>7} {:>8.3} {:>8.3} {:>7.3} {:>7}\n",
            g.name,
            g.grasps,
            g.build_success,
            g.second_success,
            g.agreement,
            g.kappa.map_or("-".to_owned(), |k| format!("{k:.3}"))
        ));
    }
    for (id, why) in &r.skipped_objects {
        s.push_str(&format!("skipped {id}: {why}\n"));
    }
    s
}

/// The `[grasp_label.user_gripper]` table of `path`, its `mjcf` resolved against the file and
/// checked (the MJCF compiles and the adapter's names exist).
pub fn user_gripper_from_file(path: &std::path::Path) -> Result<UserGripper> {
    #[derive(serde::Deserialize)]
    struct File {
        grasp_label: Section,
    }
    #[derive(serde::Deserialize)]
    struct Section {
        user_gripper: UserGripper,
    }
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let file: File = toml::from_str(&text).with_context(|| {
        format!(
            "{}: expected a [grasp_label.user_gripper] table (see `langshape label-agreement --help`)",
            path.display()
        )
    })?;
    let mut u = file.grasp_label.user_gripper;
    let base = path.parent().unwrap_or_else(|| std::path::Path::new("."));
    u.mjcf = base.join(&u.mjcf);
    u.load()
        .with_context(|| format!("{}: the user gripper", path.display()))?;
    Ok(u)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kappa_is_one_for_identical_labels_and_zero_for_independent_ones() {
        let same = [(true, true), (false, false), (true, true), (false, false)];
        assert_eq!(kappa(&same), (1.0, Some(1.0)));
        // Independent: each of the four combinations once.
        let independent = [(true, true), (true, false), (false, true), (false, false)];
        assert_eq!(kappa(&independent), (0.5, Some(0.0)));
        assert_eq!(kappa(&[(true, true)]).1, None);
    }
}
