//! The enumerated values of the subcommands' flags, as clap value enums: `--help` lists each
//! flag's possible values and clap rejects any other value with that list, before a command
//! runs. Each maps to the library's own enum, or to its spelling where the library takes a
//! string (the manifest keys the flags override are strings).

use clap::ValueEnum;
use clap::builder::PossibleValue;
use langshape_language::Mode;

/// Which split column selects the examples (`splits` table).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum SplitModeArg {
    /// Parts of one object may fall in different sets.
    PartWise,
    /// Every part of an object is in the same set.
    ObjectWise,
}

impl SplitModeArg {
    /// The split column's name, as the manifest spells it.
    pub fn as_str(self) -> &'static str {
        self.library().as_str()
    }

    /// The library's split mode.
    pub fn library(self) -> langshape_downstream::input::SplitMode {
        match self {
            Self::PartWise => langshape_downstream::input::SplitMode::PartWise,
            Self::ObjectWise => langshape_downstream::input::SplitMode::ObjectWise,
        }
    }
}

/// One set of a split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SplitArg {
    /// The training set.
    Train,
    /// The validation set (model selection).
    Val,
    /// The test set (the paper's figures).
    Test,
}

impl SplitArg {
    /// The set's name in the `splits` table.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Train => "train",
            Self::Val => "val",
            Self::Test => "test",
        }
    }
}

/// A language mode as a flag value: the language crate's own [`Mode`], so the spellings and
/// the list of modes have one source.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModeArg(pub Mode);

/// Every mode, in [`Mode::ALL`]'s order (clap lists them so in `--help`).
const MODE_ARGS: [ModeArg; Mode::ALL.len()] = {
    let mut out = [ModeArg(Mode::FullData); Mode::ALL.len()];
    let mut i = 0;
    while i < out.len() {
        out[i] = ModeArg(Mode::ALL[i]);
        i += 1;
    }
    out
};

impl ValueEnum for ModeArg {
    fn value_variants<'a>() -> &'a [Self] {
        &MODE_ARGS
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(self.0.as_str()).help(self.0.summary()))
    }
}

impl ModeArg {
    /// The mode's name, as the `language` table and the manifest spell it.
    pub fn as_str(self) -> &'static str {
        self.0.as_str()
    }

    /// The names of `modes`, in the order given.
    pub fn names(modes: &[ModeArg]) -> Vec<String> {
        modes.iter().map(|m| m.as_str().to_string()).collect()
    }
}

/// Where the grounding model runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DeviceArg {
    /// The CPU.
    Cpu,
    /// The first CUDA GPU.
    Cuda,
}

impl DeviceArg {
    /// The device's name, as the library takes it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Cpu => "cpu",
            Self::Cuda => "cuda",
        }
    }
}

/// Which candidate generator samples grasps on an observed cloud.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum SamplerArg {
    /// GPD-style: works on one partial view.
    ClosingRegion,
    /// Dex-Net-style: the far contact must be observed (merged or full clouds).
    Antipodal,
}

impl From<SamplerArg> for langshape_grasp_detect::Sampler {
    fn from(s: SamplerArg) -> Self {
        match s {
            SamplerArg::ClosingRegion => Self::ClosingRegion,
            SamplerArg::Antipodal => Self::Antipodal,
        }
    }
}

/// Where the grasp scorer's examples come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ExamplesArg {
    /// The build's labelled grasps, each cropped from one partial view.
    Dataset,
    /// The detector's candidates on the split's views, tried in MuJoCo on each view's table.
    Detected,
}

impl From<ExamplesArg> for langshape_grasp_score::ExampleSource {
    fn from(e: ExamplesArg) -> Self {
        match e {
            ExamplesArg::Dataset => Self::Dataset,
            ExamplesArg::Detected => Self::Detected,
        }
    }
}

/// The point encoder of a fresh grasp scorer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ScorerEncoderArg {
    /// Shared MLP + max-pool (PointNetGPD's encoder).
    #[value(name = "pointnet")]
    PointNet,
    /// Single-scale-grouping set abstraction.
    #[value(name = "pointnet++", alias = "pointnet_plus_plus")]
    PointNetPlusPlus,
}

impl From<ScorerEncoderArg> for langshape_grasp_score::EncoderKind {
    fn from(e: ScorerEncoderArg) -> Self {
        match e {
            ScorerEncoderArg::PointNet => Self::PointNet,
            ScorerEncoderArg::PointNetPlusPlus => Self::PointNetPlusPlus,
        }
    }
}

/// A grounding method of the paper's Table I.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// LangPartGPD: frozen sentence encoder, PointNet++, fusion MLP.
    Langpartgpd,
    /// Scratch-grounding: a Transformer text encoder trained from scratch.
    Scratch,
    /// Zero-grounding: only the part segmentation network is trained.
    Zero,
}

impl From<MethodArg> for langshape_grounding::Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Langpartgpd => Self::Langpartgpd,
            MethodArg::Scratch => Self::Scratch,
            MethodArg::Zero => Self::Zero,
        }
    }
}

/// A compositional subset of the paper's Table III.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CompositionalArg {
    /// The `table` subset.
    Table,
    /// The `mug` subset.
    Mug,
}

impl CompositionalArg {
    /// The subset's name, as the manifest spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Table => "table",
            Self::Mug => "mug",
        }
    }
}

/// The training data of a compositional subset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum CompositionalTrainArg {
    /// Training data related to the test objects.
    Related,
    /// Training data not related to them.
    NonRelated,
}

impl CompositionalTrainArg {
    /// The role's name, as the manifest spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Related => "related",
            Self::NonRelated => "non_related",
        }
    }
}

/// Which cloud a grounding example shows the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum InputKindArg {
    /// One rendered camera view (the paper's setting).
    Partial,
    /// The views of one table placement merged.
    Merged,
    /// The 10,000-point cloud sampled on the whole surface.
    Full,
}

impl From<InputKindArg> for langshape_grounding::InputKind {
    fn from(k: InputKindArg) -> Self {
        match k {
            InputKindArg::Partial => Self::Partial,
            InputKindArg::Merged => Self::Merged,
            InputKindArg::Full => Self::Full,
        }
    }
}

/// Which observations the grasping benchmark detects on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ObservationArg {
    /// One camera view (the paper's single-camera setting).
    Partial,
    /// The views of one placement merged.
    Placement,
    /// The full 10,000-point cloud.
    Full,
}

impl From<ObservationArg> for langshape_downstream::benchmark::Observation {
    fn from(o: ObservationArg) -> Self {
        match o {
            ObservationArg::Partial => Self::Partial,
            ObservationArg::Placement => Self::Placement,
            ObservationArg::Full => Self::Full,
        }
    }
}

/// One of the paper's grounding tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TableArg {
    /// Table I: each method on the part-wise and object-wise splits.
    #[value(name = "I", alias = "1")]
    One,
    /// Table II: one row per language mode.
    #[value(name = "II", alias = "2")]
    Two,
    /// Table III: the compositional subsets.
    #[value(name = "III", alias = "3")]
    Three,
}

impl From<TableArg> for langshape_downstream::grounding::eval::Table {
    fn from(t: TableArg) -> Self {
        match t {
            TableArg::One => Self::I,
            TableArg::Two => Self::II,
            TableArg::Three => Self::III,
        }
    }
}

/// How `preview` colours the grasps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ColourByArg {
    /// The nominal MuJoCo label: green success, red failure.
    Outcome,
    /// The robust success probability: red 0, amber 0.5, green 1.
    Robust,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The flags accept exactly the spellings the libraries parse, so a value clap lets
    /// through is one the library knows.
    #[test]
    fn every_value_is_the_library_spelling() {
        let modes: Vec<&str> = langshape_language::Mode::ALL
            .iter()
            .map(|m| m.as_str())
            .collect();
        let ours: Vec<&str> = ModeArg::value_variants()
            .iter()
            .map(|m| m.as_str())
            .collect();
        assert_eq!(ours, modes);
        for m in ModeArg::value_variants() {
            assert_eq!(
                m.to_possible_value()
                    .map(|p| p.get_name().to_string())
                    .as_deref(),
                Some(m.as_str())
            );
        }
        for s in SplitModeArg::value_variants() {
            let p = s.to_possible_value().map(|p| p.get_name().to_string());
            assert_eq!(p.as_deref(), Some(s.as_str()));
            assert!(
                s.as_str()
                    .parse::<langshape_downstream::input::SplitMode>()
                    .is_ok()
            );
        }
        for s in SplitArg::value_variants() {
            assert!(langshape_schema::splits::SPLIT_NAMES.contains(&s.as_str()));
        }
        for s in SamplerArg::value_variants() {
            let p = s.to_possible_value().map(|p| p.get_name().to_string());
            assert_eq!(
                p.as_deref(),
                Some(langshape_grasp_detect::Sampler::from(*s).as_str())
            );
        }
        for m in MethodArg::value_variants() {
            let p = m.to_possible_value().map(|p| p.get_name().to_string());
            assert_eq!(
                p.as_deref(),
                Some(langshape_grounding::Method::from(*m).as_str())
            );
        }
        for k in InputKindArg::value_variants() {
            let p = k.to_possible_value().map(|p| p.get_name().to_string());
            assert_eq!(
                p.as_deref(),
                Some(langshape_grounding::InputKind::from(*k).as_str())
            );
        }
        for o in ObservationArg::value_variants() {
            let p = o.to_possible_value().map(|p| p.get_name().to_string());
            assert_eq!(
                p.as_deref(),
                Some(langshape_downstream::benchmark::Observation::from(*o).as_str())
            );
        }
        for e in ScorerEncoderArg::value_variants() {
            let p = e.to_possible_value().map(|p| p.get_name().to_string());
            let name = p.unwrap_or_default();
            assert_eq!(
                name.parse::<langshape_grasp_score::EncoderKind>().ok(),
                Some((*e).into())
            );
        }
        for e in ExamplesArg::value_variants() {
            let p = e.to_possible_value().map(|p| p.get_name().to_string());
            let name = p.unwrap_or_default();
            assert_eq!(
                name.parse::<langshape_grasp_score::ExampleSource>().ok(),
                Some((*e).into())
            );
        }
        for t in TableArg::value_variants() {
            let p = t.to_possible_value().map(|p| p.get_name().to_string());
            let name = p.unwrap_or_default();
            assert_eq!(
                name.parse::<langshape_downstream::grounding::eval::Table>()
                    .ok(),
                Some((*t).into())
            );
        }
        let mut p = langshape_grounding::GroundingParams::default();
        for c in CompositionalArg::value_variants() {
            for t in CompositionalTrainArg::value_variants() {
                p.compositional = Some(c.as_str().to_string());
                p.compositional_train = t.as_str().to_string();
                assert_eq!(p.validate(), Ok(()), "{c:?} {t:?}");
            }
        }
    }
}
