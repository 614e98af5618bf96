//! The `langshape` command line: build, plan, status, finalize, validate, preview, slurm, k8s,
//! source generate, bench.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use langshape::commands;
use langshape::engine::executor::BuildOptions;
use langshape::manifest::Manifest;
use langshape::scale_out;

/// Build LangSHAPE-style datasets (part-labelled point clouds in a table scene) from
/// part-annotated meshes: ShapeNet, your own OBJ folders, or the embedded procedural source.
///
/// Quick start:  langshape build manifests/tiny.toml --out build/tiny
///               langshape status build/tiny
#[derive(Parser)]
#[command(name = "langshape", version, about, long_about, verbatim_doc_comment)]
struct Cli {
    /// Log filter (tracing syntax: `info`, `langshape=debug`); RUST_LOG also works.
    #[arg(long, global = true, default_value = "warn", env = "LANGSHAPE_LOG")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run (or resume) a build: every stage over every shard, skipping committed shards.
    ///
    /// Re-running a finished build does nothing; a killed build resumes where it stopped; a
    /// changed parameter re-runs only the stages that depend on it. Objects that fail are
    /// quarantined in DIR/_state/quarantine.jsonl and the build goes on.
    Build {
        /// The build manifest (TOML), e.g. manifests/tiny.toml.
        manifest: PathBuf,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: all cores). Output bytes do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// This worker's rank, for a build split over N machines sharing one --out folder
        /// (default: $SLURM_ARRAY_TASK_ID or $JOB_COMPLETION_INDEX, else 0).
        #[arg(long)]
        rank: Option<u32>,
        /// Number of workers; each takes shards i with i % N == rank. Run `finalize` after all
        /// (default: $SLURM_ARRAY_TASK_COUNT or $LANGSHAPE_WORLD_SIZE, else 1).
        #[arg(long)]
        world_size: Option<u32>,
        /// No progress bars, only errors and the summary.
        #[arg(long, short)]
        quiet: bool,
        /// Print the LLM requests the language stage would send (payloads and hashes, never
        /// the key) and exit without building or sending anything.
        #[arg(long)]
        dry_run: bool,
    },
    /// Print the stage DAG, the shard count, and what a build would run or skip.
    Plan {
        manifest: PathBuf,
        /// Compare against this existing build folder.
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Per stage: shards done / stale / missing, objects done and quarantined.
    Status {
        dir: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Check that every stage is complete and write dataset.json (after multi-rank builds).
    Finalize { dir: PathBuf },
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
    Validate {
        /// The build folder (the --out of `langshape build`).
        dir: PathBuf,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write (and with --submit, submit) a Slurm job array of N build ranks plus the
    /// dependent finalize job, into DIR/_state/slurm/.
    Slurm {
        /// The build manifest (TOML).
        manifest: PathBuf,
        /// The shared output folder every rank writes into.
        #[arg(long)]
        out: PathBuf,
        /// Array tasks (ranks); at most the manifest's build.shards.
        #[arg(long)]
        workers: u32,
        /// Slurm partition (sbatch --partition).
        #[arg(long)]
        partition: Option<String>,
        /// CPUs per task (also the build's --threads; default 1).
        #[arg(long)]
        cpus_per_task: Option<u32>,
        /// Memory per task, sbatch syntax (e.g. 8G).
        #[arg(long)]
        mem: Option<String>,
        /// Time limit per task, sbatch syntax (e.g. 04:00:00).
        #[arg(long)]
        time: Option<String>,
        /// The langshape binary the jobs run (default: this one).
        #[arg(long)]
        binary: Option<PathBuf>,
        /// Submit with `sbatch --parsable`: the array, then finalize with afterok on it.
        #[arg(long)]
        submit: bool,
    },
    /// Write a Kubernetes Indexed Job of N build pods plus the finalize Job (YAML, to stdout
    /// or --write FILE); apply with `kubectl apply -f`.
    K8s {
        /// The build manifest (TOML); embedded in the YAML as a ConfigMap.
        manifest: PathBuf,
        /// The build folder as the pods see it, on the shared volume (absolute).
        #[arg(long)]
        out: String,
        /// Pods (ranks); at most the manifest's build.shards.
        #[arg(long)]
        workers: u32,
        /// Container image holding the langshape binary.
        #[arg(long, default_value = "langshape:latest")]
        image: String,
        /// Path of the binary inside the image.
        #[arg(long, default_value = "/usr/local/bin/langshape")]
        binary: String,
        /// ReadWriteMany PersistentVolumeClaim of the shared output root.
        #[arg(long, default_value = "langshape-data")]
        pvc: String,
        /// Where the pods mount the claim.
        #[arg(long, default_value = "/data")]
        mount: String,
        /// CPU request per pod (a whole number also sets the build's --threads).
        #[arg(long)]
        cpu: Option<String>,
        /// Memory request per pod (e.g. 8Gi).
        #[arg(long)]
        memory: Option<String>,
        /// Write the YAML to this file instead of stdout.
        #[arg(long)]
        write: Option<PathBuf>,
    },
    /// Work with sources.
    Source {
        #[command(subcommand)]
        command: SourceCommand,
    },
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
    Preview {
        /// A build folder (after `langshape build`).
        dir: PathBuf,
        /// Object id `<synset>/<model_id>`, a unique part of one, or a category name (its
        /// first object).
        #[arg(long)]
        object: String,
        /// Observation: 0 = full cloud, 1-12 = partial views.
        #[arg(long, default_value_t = 0)]
        view: u16,
        /// The PNG to write.
        #[arg(long)]
        out: PathBuf,
        /// Only this part's grasps, and a sentence about it (a part name, e.g. handle;
        /// default: all grasps, sentence about the part with the most successful grasps).
        #[arg(long)]
        part: Option<String>,
        /// Language mode of the caption sentence (full_data, known_all,
        /// part_known_object_unknown, part_unknown_object_known, part_unknown_object_unknown,
        /// part_object_fragment, one_best_part).
        #[arg(long, default_value = "known_all")]
        mode: String,
        /// Grasps drawn at most, balanced between successes and failures.
        #[arg(long, default_value_t = 8)]
        grasps: usize,
        /// Image width in pixels (480-4096); the height follows the layout.
        #[arg(long, default_value_t = 1024)]
        width: u32,
    },
    /// Train the 3D part language grounding model (PointNet++ + frozen all-MiniLM-L6-v2 +
    /// fusion, BCE, Adam) on a finished build's train split; checkpoints into --out after
    /// every epoch and resumes from it.
    ///
    /// Example:  langshape train-grounding build/tiny --out build/grounding --epochs 2
    #[command(verbatim_doc_comment)]
    /// Train a 3D part language grounding model (the paper's LangPartGPD, or the
    /// Zero-grounding / Scratch-grounding baselines) on a finished build.
    ///
    /// INPUT is a manifest with a `[grounding]` section (e.g. manifests/grounding.toml; the
    /// build folder is --data, default build/<build.name>) or a build folder (its recorded
    /// manifest's `[grounding]` is used). Flags override the section's keys. The last epoch
    /// is checkpointed into --out after every epoch (rerun the same command to resume), the
    /// epoch with the best validation Part avg IoU into --out/best.
    ///
    /// Example: langshape train-grounding manifests/grounding.toml --method scratch --split-mode object_wise
    TrainGrounding {
        input: PathBuf,
        /// With a manifest: the build folder (default build/<build.name>).
        #[arg(long)]
        data: Option<PathBuf>,
        /// The checkpoint folder (default: <build>-models/<method>-<split mode>[-<subset>-<train>]).
        #[arg(long)]
        out: Option<PathBuf>,
        /// langpartgpd, scratch or zero.
        #[arg(long)]
        method: Option<String>,
        /// part_wise or object_wise.
        #[arg(long)]
        split_mode: Option<String>,
        /// Language modes to train on (comma-separated; the paper's Table I: full_data).
        #[arg(long, value_delimiter = ',')]
        modes: Option<Vec<String>>,
        /// A compositional subset instead of the split: table or mug (the paper's Table III).
        #[arg(long)]
        compositional: Option<String>,
        /// With --compositional: related or non_related training data.
        #[arg(long)]
        compositional_train: Option<String>,
        /// partial (one camera view), merged (a placement's views) or full (10,000 points).
        #[arg(long)]
        input_kind: Option<String>,
        /// Epochs in all (the paper: 160); a resumed run continues up to this.
        #[arg(long)]
        epochs: Option<u32>,
        /// The paper: 128.
        #[arg(long)]
        batch_size: Option<usize>,
        /// Adam learning rate (the paper: 1e-3).
        #[arg(long)]
        lr: Option<f64>,
        #[arg(long)]
        seed: Option<u64>,
        /// At most this many training examples per epoch (a seeded subset).
        #[arg(long)]
        max_examples: Option<usize>,
        /// Validation examples scored after each epoch for model selection.
        #[arg(long)]
        val_max_examples: Option<usize>,
        /// A BERT-family checkpoint folder (config.json, tokenizer.json, model.safetensors);
        /// default: all-MiniLM-L6-v2 from .tools/venv.
        #[arg(long)]
        encoder: Option<PathBuf>,
        /// cpu, or cuda (a build with `--features cuda`).
        #[arg(long, default_value = "cpu")]
        device: String,
    },
    /// The paper's grounding metrics (Accuracy, Part / Object / Instance avg IoU) of trained
    /// models on a build, laid out like the paper's Table I, II or III.
    ///
    /// Each model is evaluated on the test split of the split mode (or compositional subset)
    /// it was trained on. Table I: its own language modes; Table II: every language mode
    /// separately; Table III: the compositional subset with its two part columns.
    ///
    /// Example: langshape eval build/grounding --model M1 --model M2 --table I --paper
    Eval {
        /// A finished build folder.
        dir: PathBuf,
        /// A training folder from train-grounding (its best/ epoch is used); repeatable.
        #[arg(long, required = true)]
        model: Vec<PathBuf>,
        /// I, II or III.
        #[arg(long, default_value = "I")]
        table: String,
        /// The split to evaluate on (test; val or train to inspect).
        #[arg(long, default_value = "test")]
        split: String,
        /// Evaluate on these language modes instead of the model's own (comma-separated).
        #[arg(long, value_delimiter = ',')]
        modes: Option<Vec<String>>,
        /// Print the paper's numbers beside ours.
        #[arg(long)]
        paper: bool,
        #[arg(long)]
        encoder: Option<PathBuf>,
        #[arg(long, default_value_t = 32)]
        batch_size: usize,
        /// At most this many test examples per row (a seeded subset).
        #[arg(long)]
        max_examples: Option<usize>,
        #[arg(long, default_value = "cpu")]
        device: String,
        /// Also write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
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
    Ground {
        /// The cloud, by extension: .ply (ascii or binary_little_endian; the vertex
        /// element's x, y, z), .npy (float32 or float64, shape (N, 3), or (N, C>=3) with
        /// x, y, z first), or a build's clouds/shard-*.parquet with --row. Metres, any frame.
        #[arg(long)]
        cloud: PathBuf,
        /// The instruction, e.g. "pour with the mug, hold its handle".
        #[arg(long)]
        query: String,
        /// A checkpoint folder from `langshape train-grounding` (checkpoint.json,
        /// model.safetensors).
        #[arg(long)]
        model: PathBuf,
        /// The frozen sentence encoder's folder (config.json, tokenizer.json,
        /// model.safetensors); default: all-MiniLM-L6-v2 from .tools/venv.
        #[arg(long)]
        encoder: Option<PathBuf>,
        /// With a .parquet clouds table: the row (cloud) to ground in, from 0.
        #[arg(long)]
        row: Option<usize>,
        /// Write the result: .json (mask, probabilities, region) or .npy (probabilities).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Draw the result as a PNG.
        #[arg(long)]
        preview: Option<PathBuf>,
        /// A point is grounded when its probability is above this.
        #[arg(long, default_value_t = 0.5)]
        threshold: f32,
        /// Seed of the point sample the model sees.
        #[arg(long, default_value_t = 2026)]
        seed: u64,
    },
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
    /// Example:  langshape train-scorer build/tiny --out build/scorer --epochs 5
    ///           langshape train-scorer manifests/tiny.toml      (build/tiny, out build/tiny-models/scorer-part_wise)
    #[command(verbatim_doc_comment)]
    TrainScorer {
        /// A manifest (its build folder is --data, default build/<build.name>) or a finished
        /// build folder (with dataset.json and grasp_labels; its recorded manifest is used).
        input: PathBuf,
        /// The build folder when INPUT is a manifest.
        #[arg(long)]
        data: Option<PathBuf>,
        /// The checkpoint folder (model.safetensors + checkpoint.json); default
        /// <build>-models/scorer-<split_mode>.
        #[arg(long)]
        out: Option<PathBuf>,
        /// part_wise or object_wise.
        #[arg(long)]
        split_mode: Option<String>,
        /// Epochs in all; a resumed run continues up to this.
        #[arg(long)]
        epochs: Option<u32>,
        #[arg(long)]
        batch_size: Option<usize>,
        /// Adam learning rate.
        #[arg(long)]
        lr: Option<f64>,
        #[arg(long)]
        seed: Option<u64>,
        /// pointnet or pointnet++ (a fresh model only).
        #[arg(long)]
        encoder: Option<String>,
        /// Points per crop (a fresh model only).
        #[arg(long)]
        num_points: Option<usize>,
        /// At most this many training examples per epoch.
        #[arg(long)]
        max_examples: Option<usize>,
        /// dataset (the build's labelled grasps) or detected (the detector's candidates on
        /// the split's views, tried in MuJoCo on each view's table).
        #[arg(long)]
        examples: Option<String>,
        /// Also write the final metrics and training figures as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The grasp scorer's metrics (accuracy, precision, recall, AUC, top-1 success per part)
    /// on one split of a build.
    EvalScorer {
        dir: PathBuf,
        /// A checkpoint folder from train-scorer (its best/ when it has one).
        #[arg(long)]
        model: PathBuf,
        #[arg(long, default_value = "part_wise")]
        split_mode: String,
        #[arg(long, default_value = "test")]
        split: String,
        /// dataset (the build's labelled grasps) or detected (the detector's candidates on
        /// the split's views, tried in MuJoCo on each view's table).
        #[arg(long, default_value = "dataset")]
        examples: String,
        /// With --examples detected: sample with this manifest's [grasp_detect] (the one
        /// the scorer was trained under, e.g. manifests/grounding-occluded.toml) instead of
        /// the build's.
        #[arg(long, value_name = "MANIFEST")]
        detect: Option<PathBuf>,
        /// Also write the metrics as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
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
    Grasp {
        /// A build's clouds/shard-*.parquet (with --row), or a .ply / .npy cloud (metres).
        #[arg(long)]
        cloud: PathBuf,
        /// Row of the file (0-based; a build's object has 13 rows: 0 full, 1-12 partial).
        #[arg(long, default_value_t = 0)]
        row: usize,
        #[arg(long)]
        query: Option<String>,
        /// A grounding checkpoint folder (train-grounding); default: the ORACLE region.
        #[arg(long)]
        grounding: Option<PathBuf>,
        /// With --grounding: the model's probability a point must exceed to be in the
        /// region (0.5 is the model's own cut; higher keeps only its confident core, which
        /// puts fewer contacts on a neighbouring part at the cost of fewer candidates).
        #[arg(long, default_value_t = langshape::grasp_bench::DEFAULT_REGION_THRESHOLD)]
        region_threshold: f32,
        /// A grasp scorer checkpoint folder, or `quality`; default: random selection.
        #[arg(long)]
        scorer: Option<PathBuf>,
        /// Also draw the cloud and the chosen grasp into this PNG (build clouds only).
        #[arg(long)]
        preview: Option<PathBuf>,
        /// The sensor's position X,Y,Z in the cloud's frame (metres): normals face it and
        /// approaches come from its side. Default: a clouds row's camera; else normals face
        /// away from the cloud's centroid.
        #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
        viewpoint: Option<[f64; 3]>,
        /// Sample with this manifest's [grasp_detect] (the one the scorer was trained
        /// under, e.g. manifests/grounding-occluded.toml) instead of the build's (a clouds
        /// row) or the defaults (a PLY / NPY file).
        #[arg(long, value_name = "MANIFEST")]
        detect: Option<PathBuf>,
        /// closing_region (GPD-style, works on one partial view) or antipodal (the far
        /// contact must be observed: merged or full clouds); default: the [grasp_detect]
        /// sampler in use (closing_region).
        #[arg(long)]
        sampler: Option<String>,
        #[arg(long, default_value_t = 2026)]
        seed: u64,
        /// Also write the result as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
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
    BenchmarkGrasping {
        /// A manifest (its build folder is --data, default build/<build.name>) or a finished
        /// build folder (with dataset.json); [grasp_detect] comes from it.
        input: PathBuf,
        /// The build folder when INPUT is a manifest.
        #[arg(long)]
        data: Option<PathBuf>,
        /// part_wise or object_wise.
        #[arg(long, default_value = "part_wise")]
        split_mode: String,
        /// train, val or test.
        #[arg(long, default_value = "test")]
        split: String,
        /// Language mode of the rows without one_best_part.
        #[arg(long, default_value = "part_object_fragment")]
        mode: String,
        /// At most this many instructions per set (mode / one_best_part), seeded order.
        #[arg(long)]
        max_instructions: Option<usize>,
        /// partial (one camera view), placement (the views of one placement merged) or full
        /// (the full 10,000-point cloud).
        #[arg(long, default_value = "partial")]
        observation: String,
        /// A grounding checkpoint folder; default: the ORACLE region.
        #[arg(long)]
        grounding: Option<PathBuf>,
        /// With --grounding: the model's probability a point must exceed to be in the
        /// region (0.5 is the model's own cut; higher keeps only its confident core, which
        /// puts fewer contacts on a neighbouring part at the cost of fewer candidates).
        #[arg(long, default_value_t = langshape::grasp_bench::DEFAULT_REGION_THRESHOLD)]
        region_threshold: f32,
        /// A grasp scorer checkpoint folder, or `quality` (the default until one is wired).
        #[arg(long)]
        scorer: Option<PathBuf>,
        /// closing_region (GPD-style, works on one partial view) or antipodal (the far
        /// contact must be observed: merged or full clouds); default: the build manifest's
        /// grasp_detect.sampler (closing_region).
        #[arg(long)]
        sampler: Option<String>,
        /// Default: the build's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Run the trials of a view's grasps without the view's table (the labels' scene:
        /// gravity -y, nothing under the object).
        #[arg(long)]
        no_sim_table: bool,
        /// Also write the table and every instruction's outcome as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Without MANIFEST: time the per-object stages on procedural objects, one core. With
    /// MANIFEST (e.g. manifests/bench.toml): build it end to end in a temporary folder at
    /// each --threads count and at 2x the objects, and print per stage objects per minute,
    /// ms per object, ms per MuJoCo trial, peak memory, 1 -> 2 thread scaling, table sizes.
    Bench {
        /// A build manifest to benchmark end to end (per-stage micro-benchmark when absent).
        manifest: Option<PathBuf>,
        /// With MANIFEST: thread counts to build with (comma-separated; scaling is relative
        /// to the first).
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        /// With MANIFEST: skip the 2x-objects build that checks peak memory.
        #[arg(long)]
        no_memory_check: bool,
        /// With MANIFEST: also write the figures as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
        /// With MANIFEST: keep the build folders here instead of a removed temp folder.
        #[arg(long)]
        keep: Option<PathBuf>,
        /// Internal: run one benchmark configuration into this folder and print its figures.
        #[arg(long, hide = true)]
        child_out: Option<PathBuf>,
        #[arg(long, hide = true, default_value_t = 1)]
        child_threads: usize,
        #[arg(long, hide = true, default_value_t = 1)]
        child_scale: u32,
        /// Objects per category.
        #[arg(long, default_value_t = 2)]
        per_category: u32,
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Repeat each measurement and keep the fastest run.
        #[arg(long, default_value_t = 3)]
        repeats: u32,
    },
}

#[derive(Subcommand)]
enum SourceCommand {
    /// Write the procedural source tree in the ShapeNetCore v2 / ShapeNet-part v0 layouts.
    Generate {
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 1)]
        per_category: u32,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Comma-separated categories (default: all 16).
        #[arg(long, value_delimiter = ',')]
        categories: Option<Vec<String>>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .or_else(|_| tracing_subscriber::EnvFilter::try_new(&cli.log))
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    match run(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Build {
            manifest,
            out,
            threads,
            rank,
            world_size,
            quiet,
            dry_run,
        } => {
            if dry_run {
                langshape::steps::language::dry_run(&manifest, &out)?;
                return Ok(ExitCode::SUCCESS);
            }
            let ranks = scale_out::resolve_ranks(rank, world_size, &|k| std::env::var(k).ok())?;
            for note in &ranks.overridden {
                tracing::warn!("{note}");
            }
            let (rank, world_size) = (ranks.rank, ranks.world_size);
            let opts = BuildOptions {
                threads,
                rank,
                world_size,
                quiet,
            };
            let report = commands::build(&manifest, &out, &opts).with_context(|| {
                format!("build of {} into {}", manifest.display(), out.display())
            })?;
            langshape::outln!(
                "{:<16} {:>8} {:>8} {:>9} {:>12} {:>9}",
                "stage",
                "run",
                "skipped",
                "objects",
                "quarantined",
                "seconds"
            );
            for s in &report.stages {
                langshape::outln!(
                    "{:<16} {:>8} {:>8} {:>9} {:>12} {:>9.2}",
                    s.stage,
                    s.shards_run,
                    s.shards_skipped,
                    s.objects_done,
                    s.quarantined,
                    s.seconds
                );
            }
            langshape::outln!(
                "{} objects in the source, {} rejected by the scan; quarantine report: {}",
                report.objects_in_source,
                report.source_issues,
                out.join("_state/quarantine.jsonl").display()
            );
            if report.finalized {
                langshape::outln!("dataset written: {}", out.join("dataset.json").display());
            } else {
                langshape::outln!(
                    "rank {rank} of {world_size} done; run `langshape finalize {}` after every rank",
                    out.display()
                );
            }
            if report.objects_built() == 0 && report.objects_in_source > 0 {
                eprintln!("error: no object could be built; see the quarantine report");
                return Ok(ExitCode::from(2));
            }
            if report.objects_in_source == 0 {
                eprintln!("error: the source has no objects; check the manifest's [source]");
                return Ok(ExitCode::from(2));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Plan {
            manifest,
            out,
            json,
        } => {
            let s = commands::plan(&manifest, out.as_deref())?;
            if json {
                langshape::outln!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                commands::print_status(&s, None);
                langshape::outln!(
                    "a build would run the shards counted as stale or missing and skip those done"
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Status { dir, json } => {
            let s = commands::status(&dir)?;
            if json {
                langshape::outln!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                commands::print_status(&s, Some(&dir));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Finalize { dir } => {
            commands::finalize(&dir)?;
            langshape::outln!("dataset written: {}", dir.join("dataset.json").display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Validate { dir, json } => {
            let report = langshape::validate::validate(&dir)
                .with_context(|| format!("validating {}", dir.display()))?;
            if json {
                langshape::outln!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                for v in &report.violations {
                    langshape::outln!("{v}");
                }
                langshape::outln!(
                    "{}: {} files, {} rows checked, {} violation(s)",
                    dir.display(),
                    report.files_checked,
                    report.rows_checked,
                    report.violations.len()
                );
            }
            Ok(if report.ok() {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
        Command::Slurm {
            manifest,
            out,
            workers,
            partition,
            cpus_per_task,
            mem,
            time,
            binary,
            submit,
        } => {
            let m = Manifest::load(&manifest)?;
            let abs = |p: &std::path::Path| std::path::absolute(p);
            let binary = match binary {
                Some(b) => b,
                None => std::env::current_exe().context("locating this binary")?,
            };
            let spec = scale_out::SlurmSpec {
                binary: abs(&binary)?,
                manifest: abs(&manifest)?,
                out: abs(&out)?,
                name: m.build.name.clone(),
                workers,
                shards: m.build.shards,
                partition,
                cpus_per_task,
                mem,
                time,
            };
            let files = scale_out::slurm_files(&spec)?;
            let dir = scale_out::write_slurm_files(&spec.out, &files)?;
            langshape::outln!(
                "wrote {0}/build.sbatch ({workers} tasks), {0}/finalize.sbatch, {0}/submit.sh",
                dir.display()
            );
            if submit {
                let (array, fin) = scale_out::submit_slurm(&dir)?;
                langshape::outln!(
                    "submitted build array job {array} and finalize job {fin} (afterok:{array})"
                );
            } else {
                langshape::outln!("submit with: bash {}/submit.sh", dir.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::K8s {
            manifest,
            out,
            workers,
            image,
            binary,
            pvc,
            mount,
            cpu,
            memory,
            write,
        } => {
            let m = Manifest::load(&manifest)?;
            let text = std::fs::read_to_string(&manifest)
                .with_context(|| format!("reading {}", manifest.display()))?;
            let yaml = scale_out::k8s_yaml(&scale_out::K8sSpec {
                name: m.build.name.clone(),
                manifest_text: text,
                out,
                workers,
                shards: m.build.shards,
                image,
                binary,
                pvc,
                mount,
                cpu,
                memory,
            })?;
            match write {
                Some(p) => {
                    std::fs::write(&p, yaml).with_context(|| format!("writing {}", p.display()))?;
                    eprintln!(
                        "wrote {}; apply with: kubectl apply -f {}",
                        p.display(),
                        p.display()
                    );
                }
                None => langshape::outln!("{}", yaml.trim_end_matches('\n')),
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Source {
            command:
                SourceCommand::Generate {
                    out,
                    per_category,
                    seed,
                    categories,
                },
        } => {
            let n = commands::generate_source(&out, per_category, seed, categories)?;
            langshape::outln!("wrote {n} procedural objects under {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Preview {
            dir,
            object,
            view,
            out,
            part,
            mode,
            grasps,
            width,
        } => {
            let r = langshape::preview::preview(&langshape::preview::PreviewRequest {
                dir,
                object,
                view,
                part,
                mode,
                max_grasps: grasps,
                width_px: width,
            })?;
            langshape::preview::write_png(&out, &r.png)?;
            langshape::outln!(
                "wrote {} ({}x{}): {}, {} of {} grasps drawn",
                out.display(),
                r.width_px,
                r.height_px,
                r.object_id,
                r.grasps_drawn,
                r.grasps_total
            );
            if let Some(s) = &r.sentence {
                langshape::outln!("caption: {s}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::TrainGrounding {
            input,
            data,
            out,
            method,
            split_mode,
            modes,
            compositional,
            compositional_train,
            input_kind,
            epochs,
            batch_size,
            lr,
            seed,
            max_examples,
            val_max_examples,
            encoder,
            device,
        } => {
            use langshape::grounding::{TrainOverrides, resolve_training};
            let req = resolve_training(
                &input,
                data,
                out,
                TrainOverrides {
                    method,
                    split_mode,
                    modes,
                    compositional,
                    compositional_train,
                    input: input_kind,
                    epochs,
                    batch_size,
                    learning_rate: lr,
                    seed,
                    max_examples,
                    val_max_examples,
                    encoder,
                },
                device,
            )?;
            let summary = langshape::grounding::train(&req)?;
            match &summary.report {
                Some(r) => {
                    langshape::outln!(
                        "best epoch {} on validation:",
                        summary.record.best_epoch.unwrap_or(0)
                    );
                    print_metrics(r);
                }
                None => match (
                    summary.record.best_epoch,
                    summary.record.best_val_part_avg_iou,
                ) {
                    (Some(e), Some(iou)) => langshape::outln!(
                        "best epoch {e} (an earlier run): validation Part avg IoU {:.1}",
                        100.0 * iou
                    ),
                    _ => langshape::outln!("no validation split: the last epoch is the model"),
                },
            }
            langshape::outln!("checkpoint: {}", summary.best_dir.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Eval {
            dir,
            model,
            table,
            split,
            modes,
            paper,
            encoder,
            batch_size,
            max_examples,
            device,
            json,
        } => {
            let table: langshape::grounding_eval::Table = table.parse()?;
            let rows =
                langshape::grounding_eval::eval_table(&langshape::grounding_eval::EvalRequest {
                    dir,
                    models: model,
                    table,
                    split,
                    modes,
                    encoder,
                    batch_size,
                    max_examples,
                    device,
                })?;
            langshape::outln!("{}", langshape::grounding_eval::render(table, &rows, paper));
            if let Some(path) = json {
                langshape::grounding_eval::write_json(&path, table, &rows)?;
                langshape::outln!("rows written to {}", path.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Ground {
            cloud,
            query,
            model,
            encoder,
            row,
            out,
            preview,
            threshold,
            seed,
        } => {
            langshape::ground::ground_command(&langshape::ground::GroundRequest {
                cloud,
                row,
                query,
                model,
                encoder,
                out,
                preview,
                threshold,
                seed,
            })?;
            Ok(ExitCode::SUCCESS)
        }
        Command::TrainScorer {
            input,
            data,
            out,
            split_mode,
            epochs,
            batch_size,
            lr,
            seed,
            encoder,
            num_points,
            max_examples,
            examples,
            json,
        } => {
            let (mut p, detect, dir) = langshape::scorer::resolve_input(&input, data)?;
            if let Some(v) = examples {
                p.examples = v.parse().map_err(|e: String| anyhow::anyhow!(e))?;
            }
            if let Some(v) = split_mode {
                p.split_mode = v;
            }
            if let Some(v) = epochs {
                p.epochs = v;
            }
            if let Some(v) = batch_size {
                p.batch_size = v;
            }
            if let Some(v) = lr {
                p.learning_rate = v;
            }
            if let Some(v) = seed {
                p.seed = v;
            }
            if let Some(v) = encoder {
                p.encoder = v.parse()?;
            }
            if let Some(v) = num_points {
                p.num_points = v;
            }
            if max_examples.is_some() {
                p.max_examples_per_epoch = max_examples;
            }
            let out = out.unwrap_or_else(|| langshape::scorer::default_out(&dir, &p.split_mode));
            let r = langshape::scorer::train(&langshape::scorer::TrainScorerOptions {
                dir,
                out: out.clone(),
                params: p,
                detect,
            })?;
            langshape::outln!(
                "{} split: {}",
                r.evaluated_on,
                langshape::scorer::format_metrics(&r.metrics)
            );
            if let Some(eps) = r.train_examples_per_s {
                langshape::outln!("training: {eps:.0} examples/s");
            }
            langshape::outln!(
                "checkpoint: {} (the best validation epoch, {}, in {}: what --scorer {} loads)",
                out.display(),
                r.best_epoch,
                out.join(langshape::scorer::BEST_DIR).display(),
                out.display()
            );
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&r)? + "\n")
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::EvalScorer {
            dir,
            model,
            split_mode,
            split,
            examples,
            detect,
            json,
        } => {
            let examples: langshape_grasp_score::ExampleSource =
                examples.parse().map_err(|e: String| anyhow::anyhow!(e))?;
            if detect.is_some() && examples != langshape_grasp_score::ExampleSource::Detected {
                anyhow::bail!(
                    "--detect sets how detected examples are sampled; add --examples detected"
                );
            }
            let m = langshape::scorer::eval(
                &dir,
                &model,
                split_mode.parse()?,
                &split,
                examples,
                detect.as_deref(),
            )?;
            langshape::outln!("{split} split: {}", langshape::scorer::format_metrics(&m));
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&m)? + "\n")
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Grasp {
            cloud,
            row,
            query,
            grounding,
            region_threshold,
            scorer,
            preview,
            seed,
            detect,
            sampler,
            viewpoint,
            json,
        } => {
            let r = langshape::grasp_bench::grasp(&langshape::grasp_bench::GraspRequest {
                cloud,
                row,
                query,
                grounding,
                region_threshold,
                scorer,
                preview: preview.clone(),
                seed,
                detect_manifest: detect,
                sampler: sampler
                    .map(|s| s.parse().map_err(anyhow::Error::msg))
                    .transpose()?,
                viewpoint_m: viewpoint,
            })?;
            langshape::grasp_bench::print_grasp(&r);
            if let (Some(p), Some(_)) = (&preview, &r.best) {
                langshape::outln!("preview: {}", p.display());
            }
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&r)? + "\n")
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            Ok(if r.best.is_some() {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
        Command::BenchmarkGrasping {
            input,
            data,
            split_mode,
            split,
            mode,
            max_instructions,
            observation,
            grounding,
            region_threshold,
            scorer,
            seed,
            sampler,
            no_sim_table,
            json,
        } => {
            let (manifest, dir) = langshape::grounding::manifest_and_data(&input, data)?;
            let mut detect = manifest.grasp_detect;
            if let Some(s) = sampler {
                detect.sampler = s.parse().map_err(anyhow::Error::msg)?;
            }
            let r = langshape::grasp_bench::benchmark(&langshape::grasp_bench::BenchOptions {
                dir,
                split_mode: split_mode.parse()?,
                split,
                mode,
                max_instructions,
                observation: observation.parse()?,
                grounding,
                region_threshold,
                scorer,
                seed,
                detect,
                sim_table: !no_sim_table,
            })?;
            langshape::grasp_bench::print_table(&r);
            if let Some(path) = json {
                langshape::grasp_bench::write_json(&r, &path)?;
                langshape::outln!("written: {}", path.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench {
            manifest,
            threads,
            no_memory_check,
            json,
            keep,
            child_out,
            child_threads,
            child_scale,
            per_category,
            seed,
            repeats,
        } => {
            use langshape::throughput;
            match (manifest, child_out) {
                (None, _) => langshape::bench::run(per_category, seed, repeats)?,
                (Some(m), Some(out)) => {
                    let fig = throughput::run_child(&m, &out, child_threads, child_scale)?;
                    langshape::outln!(
                        "{}{}",
                        throughput::CHILD_LINE_PREFIX,
                        serde_json::to_string(&fig)?
                    );
                }
                (Some(m), None) => {
                    let report = throughput::run(&throughput::BenchOptions {
                        manifest: m,
                        threads,
                        memory_check: !no_memory_check,
                        keep,
                    })?;
                    throughput::print(&report);
                    if let Some(path) = json {
                        throughput::write_json(&report, &path)?;
                        langshape::outln!("figures written to {}", path.display());
                    }
                }
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn print_metrics(r: &langshape_grounding::MetricsReport) {
    langshape::outln!(
        "samples {}: Accuracy {:.1}  Part avg IoU {:.1}  Object avg IoU {:.1}  Instance avg IoU {:.1}",
        r.samples,
        100.0 * r.accuracy,
        100.0 * r.part_avg_iou,
        100.0 * r.object_avg_iou,
        100.0 * r.instance_avg_iou
    );
}

/// `X,Y,Z` in metres, three finite numbers.
fn parse_point(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("`{s}`: {e}; expected X,Y,Z in metres, e.g. 0,0,0.6"))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!(
            "`{s}`: expected three finite numbers X,Y,Z in metres, e.g. 0,0,0.6"
        )),
    }
}
