//! The subcommands of `langshape`, one module each: its arguments (what `--help` shows) and
//! what it runs, over the dataset and downstream applications.

use std::process::ExitCode;

use clap::Subcommand;

pub mod bench;
pub mod benchmark_grasping;
pub mod build;
pub mod draft_corpus;
pub mod eval;
pub mod eval_scorer;
pub mod finalize;
pub mod grasp;
pub mod ground;
pub mod k8s;
pub mod label_agreement;
pub mod manifest;
pub mod plan;
pub mod preview;
pub mod slurm;
pub mod source;
pub mod status;
pub mod train_grounding;
pub mod train_scorer;
pub mod validate;
pub mod values;

/// Every subcommand.
#[derive(Subcommand)]
pub enum Command {
    /// Run (or resume) a build: every stage over every shard, skipping committed shards.
    ///
    /// Re-running a finished build does nothing; a killed build resumes where it stopped; a
    /// changed parameter re-runs only the stages that depend on it. Objects that fail are
    /// quarantined in DIR/_state/quarantine.jsonl and the build goes on.
    Build(build::Args),
    /// Print the stage DAG, the shard count, and what a build would run or skip.
    Plan(plan::Args),
    /// Per stage: shards done / stale / missing, objects done and quarantined.
    Status(status::Args),
    /// Check that every stage is complete and write dataset.json (after multi-rank builds).
    Finalize(finalize::Args),
    /// Re-check a build folder: checksums, schemas and the dataset's invariants.
    ///
    /// Looks only at committed shards (those with a completion marker), so it also works on
    /// a build in progress. Checks each shard's sha256 and size against its marker and
    /// dataset.json, its Arrow schema and Parquet metadata (schema version, fingerprint), and
    /// the invariants: 1 + placements x views observations per object with the manifest's
    /// point counts (10,000 full / 4,096 per view by default), part labels of the object's
    /// category, grasps_per_part grasps per part or a recorded trial cap, every sentence
    /// obeying its language mode, every split key an (object, part) of `objects`. Prints one
    /// line per violation (file, row, what) and exits with status 1 if there is any.
    /// With --repair, damaged shards (files missing, truncated, changed or unreadable, a
    /// marker or dataset.json overwritten) run again with the build's recorded manifest and
    /// the build is validated again: the result is byte-identical to an undamaged build.
    Validate(validate::Args),
    /// Write (and with --submit, submit) a Slurm job array of N build ranks plus the
    /// dependent finalize job, into the --out folder's _state/slurm/.
    Slurm(slurm::Args),
    /// Write a Kubernetes Indexed Job of N build pods plus the finalize Job (YAML, to stdout
    /// or --write FILE); apply with `kubectl apply -f`.
    K8s(k8s::Args),
    /// Work with sources: `source generate` writes the embedded procedural source (ShapeNet
    /// layouts) to a folder.
    Source(source::Args),
    /// Have the LLM of [language.llm] draft the corpus entries a build lacks (the words of
    /// categories a mesh folder declares): synonyms, the best part, affordances, intentions.
    ///
    /// Each answer is checked against the corpus rules; what passes is appended to a corpus
    /// folder for you to review and commit, and the build reads it from there
    /// ([language] corpus = "FOLDER"). Answers are cached in FOLDER/.llm-cache.
    ///
    /// Example:  langshape draft-corpus my_objects.toml --out my_corpus
    #[command(verbatim_doc_comment)]
    DraftCorpus(draft_corpus::Args),
    /// Draw one observation of an object as a PNG: its cloud coloured by part, grasps as
    /// gripper outlines (green success, red failure), a part legend and an instruction.
    ///
    /// View 0 is the full cloud, seen by an automatic 3/4 camera; views 1-12 (default
    /// manifest) are the partial views, 1 + placement * cameras + camera, seen by their
    /// recorded camera and cropped to the object, on the table, with the grasps reachable
    /// from above the table in that placement.
    ///
    /// Example:  langshape preview build/tiny --object mug --view 5 --out build/mug.png
    #[command(verbatim_doc_comment)]
    Preview(preview::Args),
    /// Train a 3D part language grounding model (the paper's LangPartGPD: PointNet++ +
    /// frozen all-MiniLM-L6-v2 + fusion, BCE, Adam; or the Zero-grounding /
    /// Scratch-grounding baselines) on a finished build's train split.
    ///
    /// INPUT is a manifest with a `[grounding]` section (e.g. manifests/grounding.toml; the
    /// build folder is --data, default build/<build.name>) or a build folder (its recorded
    /// manifest's `[grounding]` is used). Flags override the section's keys. The last epoch
    /// is checkpointed into --out after every epoch (rerun the same command to resume), the
    /// epoch with the best validation Part avg IoU into --out/best.
    ///
    /// Examples: langshape train-grounding build/tiny --out build/grounding --epochs 2
    ///           langshape train-grounding manifests/grounding.toml --method scratch --split-mode object_wise
    #[command(verbatim_doc_comment)]
    TrainGrounding(train_grounding::Args),
    /// The paper's grounding metrics (Accuracy, Part / Object / Instance avg IoU) of trained
    /// models on a build, laid out like the paper's Table I, II or III.
    ///
    /// Each model is evaluated on the test split of the split mode (or compositional subset)
    /// it was trained on. Table I: its own language modes; Table II: every language mode
    /// separately; Table III: the compositional subset with its two part columns.
    ///
    /// Example: langshape eval build/tiny --model build/grounding --model build/zero --paper
    Eval(eval::Args),
    /// Find the points of the part an instruction asks for in a cloud, with a trained model.
    ///
    /// The paper's P(R | C, Q), for a person or an LLM. Prints the number and share of
    /// grounded points and the grounded region's centroid and axis-aligned box (metres, in
    /// the cloud's own frame). The model sees 2,048 points of the cloud (a seeded subset of
    /// a larger one, seeded repeats for a smaller one), normalised into the unit sphere;
    /// every input point then takes the probability of its nearest sampled point, so the
    /// mask covers the whole input cloud. Deterministic for a --seed.
    ///
    /// A model: train one on a finished build (first `langshape build manifests/tiny.toml
    /// --out build/tiny`):  langshape train-grounding build/tiny --out build/grounding
    /// The sentence encoder is all-MiniLM-L6-v2 from .tools/venv (scripts/setup.sh) unless
    /// --encoder names the one the model was trained with.
    ///
    /// --out FILE.json: {query, model, cloud, seed, points, threshold, grounded_points,
    ///   region {centroid_m, aabb_min_m, aabb_max_m} (null if empty), probability[], mask[]},
    ///   one probability and one mask entry per input point, in input order.
    /// --out FILE.npy: the probabilities alone, float32 ('<f4'), shape (N,).
    /// --preview FILE.png: the cloud from a 3/4 view (+y up), grounded points red (deeper
    ///   with probability), the rest grey, the query as caption; 1024x848 pixels.
    ///
    /// Examples:
    ///   langshape ground --cloud scan.ply --query "the handle of the mug" --model build/grounding
    ///   langshape ground --cloud build/tiny/clouds/shard-00000-of-00004.parquet --row 3 \
    ///       --query "grab the mug by its handle" --model build/grounding \
    ///       --out handle.json --preview handle.png
    #[command(verbatim_doc_comment)]
    Ground(ground::Args),
    /// Train the PointNetGPD-style grasp scorer on a build's MuJoCo-labelled grasps: each
    /// grasp's gripper-frame crop of a partial view (+ approach) -> success probability.
    ///
    /// Trains on the train split, prints validation accuracy / AUC / top-1 success per
    /// epoch, checkpoints into --out after every epoch and resumes from it (same dataset),
    /// and keeps the epoch of the highest validation AUC in --out/best: what --scorer,
    /// --model and load_scorer read from the folder.
    ///
    /// Settings come from the manifest's [grasp_score] section (the paper's defaults: 60
    /// epochs, batch 64, lr 5e-3, PointNet); the flags below override them.
    ///
    /// Examples: langshape train-scorer build/tiny --out build/scorer --epochs 5
    ///           langshape train-scorer manifests/tiny.toml      (build/tiny, out build/tiny-models/scorer-part_wise)
    #[command(verbatim_doc_comment)]
    TrainScorer(train_scorer::Args),
    /// The grasp scorer's metrics (accuracy, precision, recall, AUC, top-1 success per part)
    /// on one split of a build.
    EvalScorer(eval_scorer::Args),
    /// Detect a grasp on one cloud: ground the query's region, sample candidates on the
    /// observed cloud (150 trials or 20 candidates), score and select one, print its pose
    /// (cloud frame), width and score. The cloud is a row of a build's `clouds` Parquet file
    /// (its camera and table known) or a PLY / NPY file in metres (a sensor's cloud: pass
    /// --viewpoint, and --grounding for a query).
    ///
    /// Without --grounding the region is an ORACLE (the row's ground-truth labels of the part
    /// the query names); without --query the whole cloud (global sampling); without --scorer
    /// a random candidate (Random-grasp); `--scorer quality` ranks by antipodal quality.
    ///
    /// Examples: langshape grasp --cloud build/tiny/clouds/shard-00000-of-00004.parquet --row 5 --query "grasp the mug by its handle"
    ///           langshape grasp --cloud scan.ply --viewpoint 0,0,0.6 --query "the mug's handle" --grounding MODEL --scorer SCORER
    #[command(verbatim_doc_comment)]
    Grasp(grasp::Args),
    /// The paper's simulation benchmark (Table IV) on a finished build: for each instruction
    /// of the split, part grounding vs global sampling x highest-score vs random selection (x
    /// one_best_part), the chosen grasp executed with the MuJoCo trial; part-agnostic and
    /// part-specific success, relative increase, trial cost, beside the paper's figures.
    ///
    /// Examples: langshape benchmark-grasping build/medium --split-mode part_wise --json bench.json
    ///           langshape benchmark-grasping manifests/grounding.toml \
    ///               --grounding build/grounding-models/langpartgpd-part_wise/best \
    ///               --scorer build/grounding-models/scorer-part_wise
    #[command(verbatim_doc_comment)]
    BenchmarkGrasping(benchmark_grasping::Args),
    /// Re-execute a build's grasps in a second MuJoCo setup and compare the labels: on a
    /// table under the object (instead of the labels' support force), for the grasps whose
    /// hand clears it, or closed by a user MJCF gripper (e.g. the Menagerie Robotiq 2F-85)
    /// instead of the default jaw. Prints success in both, the share alike and Cohen's
    /// kappa, per category.
    ///
    /// Examples: langshape label-agreement build/tiny --setup table
    ///           langshape label-agreement build/tiny --setup gripper --gripper-toml 2f85.toml
    #[command(verbatim_doc_comment)]
    LabelAgreement(label_agreement::Args),
    /// Print the manifest reference: every key of every section with its default, unit and
    /// meaning, generated from the code (manifests/full.toml is this output).
    ///
    /// Example:  langshape manifest --defaults > my.toml
    #[command(verbatim_doc_comment)]
    Manifest(manifest::Args),
    /// Without MANIFEST: time the per-object stages on procedural objects, one core. With
    /// MANIFEST (e.g. manifests/bench.toml): build it end to end in a temporary folder at
    /// each --threads count and at 2x the objects, and print per stage objects per minute,
    /// ms per object, ms per MuJoCo trial, peak memory, 1 -> 2 thread scaling, table sizes.
    Bench(bench::Args),
}

impl Command {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<ExitCode> {
        match self {
            Command::Build(a) => build::run(a),
            Command::Plan(a) => plan::run(a),
            Command::Status(a) => status::run(a),
            Command::Finalize(a) => finalize::run(a),
            Command::Validate(a) => validate::run(a),
            Command::Slurm(a) => slurm::run(a),
            Command::K8s(a) => k8s::run(a),
            Command::Source(a) => source::run(a),
            Command::DraftCorpus(a) => draft_corpus::run(a),
            Command::Preview(a) => preview::run(a),
            Command::TrainGrounding(a) => train_grounding::run(a),
            Command::Eval(a) => eval::run(a),
            Command::Ground(a) => ground::run(a),
            Command::TrainScorer(a) => train_scorer::run(a),
            Command::EvalScorer(a) => eval_scorer::run(a),
            Command::Grasp(a) => grasp::run(a),
            Command::BenchmarkGrasping(a) => benchmark_grasping::run(a),
            Command::LabelAgreement(a) => label_agreement::run(a),
            Command::Manifest(a) => manifest::run(a),
            Command::Bench(a) => bench::run(a),
        }
    }
}
