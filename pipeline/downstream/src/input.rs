//! What every downstream command shares: the build or manifest it is given, split modes, the
//! compute device, the sentence encoder's folder, seeded subsets and progress bars.

use anyhow::Context;
use anyhow::Result;
use anyhow::bail;
use candle_core::Device;
use langshape_dataset::reader::Dataset;

use crate::sections::DownstreamManifest;
use langshape_geometry::Rng;
use langshape_geometry::gripper::GripperConfig;
use langshape_grounding::SentenceEncoder;
use langshape_grounding::minilm_dir_in_venv;
use std::collections::BTreeSet;
use std::path::Path;
use std::path::PathBuf;

/// Which split column selects the examples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SplitMode {
    /// The part-wise split: parts of one object may fall in different sets.
    PartWise,
    /// The object-wise split: every part of an object is in the same set.
    ObjectWise,
}

impl SplitMode {
    /// The split column's name (`part_wise` or `object_wise`).
    pub fn as_str(&self) -> &'static str {
        match self {
            SplitMode::PartWise => "part_wise",
            SplitMode::ObjectWise => "object_wise",
        }
    }

    /// The tables' "Split Mode" column.
    pub fn paper_name(&self) -> &'static str {
        match self {
            SplitMode::PartWise => "Part-wise",
            SplitMode::ObjectWise => "Object-wise",
        }
    }
}

impl std::str::FromStr for SplitMode {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "part_wise" => Ok(Self::PartWise),
            "object_wise" => Ok(Self::ObjectWise),
            other => bail!("split mode `{other}`: expected part_wise or object_wise"),
        }
    }
}

/// The finished build at `dir`, through the dataset's typed reader.
pub fn open(dir: &Path) -> Result<Dataset> {
    Ok(Dataset::open(dir)?)
}

/// The training data's fingerprint ([`Dataset::fingerprint`]): a checkpoint names exactly
/// the bytes it was trained on.
pub fn dataset_fingerprint(dir: &Path) -> Result<String> {
    Ok(open(dir)?.fingerprint())
}

/// `n` indices into `len` items: a seeded subset in ascending order, or, when `len < n`,
/// every item once in order followed by seeded repeats (so item `i` is at position `i`).
pub fn sample_indices(len: usize, n: usize, mut rng: Rng) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..len).collect();
    if len >= n {
        rng.shuffle(&mut idx);
        idx.truncate(n);
        idx.sort_unstable();
    } else {
        while idx.len() < n {
            idx.push(rng.below(len as u64) as usize);
        }
    }
    idx
}

/// A bar over examples with the running loss as its message (hidden when stderr is no terminal).
pub fn progress_bar(len: u64, prefix: &str) -> indicatif::ProgressBar {
    let style = indicatif::ProgressStyle::with_template(
        "{prefix:>12} [{bar:30}] {pos}/{len} examples  {per_sec}  ETA {eta}  {msg}",
    )
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
    .progress_chars("=> ");
    indicatif::ProgressBar::new(len)
        .with_style(style)
        .with_prefix(prefix.to_owned())
}

/// The device named on the command line; `cuda` needs a build with the `cuda` feature.
pub fn device(name: &str) -> Result<Device> {
    match name {
        "cpu" => Ok(Device::Cpu),
        "cuda" => Device::new_cuda(0).map_err(|e| {
            anyhow::anyhow!(
                "--device cuda: {e} (build with `cargo build --release -p langshape --features cuda` on a machine with the CUDA toolkit)"
            )
        }),
        other => bail!("--device `{other}`: expected cpu or cuda"),
    }
}

/// The venv `scripts/setup.sh` fills, found from the working directory or the binary's
/// checkout (`target/release/langshape` -> the repository root).
pub fn default_encoder_dir() -> Result<PathBuf> {
    let mut roots = vec![std::env::current_dir()?];
    if let Ok(exe) = std::env::current_exe()
        && let Some(root) = exe.ancestors().nth(3)
    {
        roots.push(root.to_path_buf());
    }
    for root in &roots {
        if let Ok(dir) = minilm_dir_in_venv(&root.join(".tools/venv")) {
            return Ok(dir);
        }
    }
    bail!(
        "all-MiniLM-L6-v2 not found under .tools/venv (run scripts/setup.sh, or set grounding.encoder / --encoder DIR)"
    )
}

pub(crate) fn encoder_dir(path: Option<&Path>) -> Result<PathBuf> {
    match path {
        Some(p) => Ok(p.to_path_buf()),
        None => default_encoder_dir(),
    }
}

pub(crate) fn load_encoder(dir: &Path, device: &Device) -> Result<SentenceEncoder> {
    SentenceEncoder::load(dir, device)
        .with_context(|| format!("loading the sentence encoder from {}", dir.display()))
}

/// Where a trainer keeps its best validation epoch inside its output folder.
pub const BEST_DIR: &str = "best";

/// `dir/best` when it holds a checkpoint (its `meta_file` written, which a save writes
/// last), else `dir`: how every trainer's folder names the model it selected.
pub(crate) fn best_or_self(dir: &Path, meta_file: &str) -> PathBuf {
    let best = dir.join(BEST_DIR);
    if best.join(meta_file).is_file() {
        best
    } else {
        dir.to_path_buf()
    }
}

/// A downstream command's INPUT: a build folder (its recorded manifest; `data` defaults to
/// it) or a manifest (the build folder is `data`, default `build/<build.name>`), with its
/// downstream sections typed and checked.
pub fn manifest_and_data(
    input: &Path,
    data: Option<PathBuf>,
) -> Result<(DownstreamManifest, PathBuf)> {
    if input.is_dir() {
        let manifest = DownstreamManifest::of_build(&open(input)?)?;
        Ok((manifest, data.unwrap_or_else(|| input.to_path_buf())))
    } else {
        let manifest = DownstreamManifest::load(input)?;
        let data = data.unwrap_or_else(|| Path::new("build").join(&manifest.dataset.build.name));
        Ok((manifest, data))
    }
}

/// The gripper a build was made with: its manifest's `[gripper]`.
pub fn dataset_gripper(dir: &Path) -> Result<GripperConfig> {
    Ok(open(dir)?.manifest().gripper.clone())
}

/// The (object, part) keys the `splits` table puts in `split` (train, val or test) of
/// `split_mode`.
pub(crate) fn split_keys(
    dir: &Path,
    split_mode: SplitMode,
    split: &str,
) -> Result<BTreeSet<(String, u8)>> {
    let mut keys: BTreeSet<(String, u8)> = BTreeSet::new();
    for rows in crate::input::open(dir)?.shards::<langshape_schema::splits::SplitRecord>()? {
        let rows = rows?;
        for r in rows {
            let s = match split_mode {
                SplitMode::PartWise => &r.part_wise,
                SplitMode::ObjectWise => &r.object_wise,
            };
            if s == split {
                keys.insert((r.object_id, r.part_label));
            }
        }
    }
    Ok(keys)
}
