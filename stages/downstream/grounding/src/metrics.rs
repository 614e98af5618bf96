//! The paper's four grounding metrics ("Evaluation Metrics"): point Accuracy, Part avg IoU,
//! Object avg IoU and Instance avg IoU.
//!
//! * **Accuracy**: grounding is binary classification of points, so accuracy is correct
//!   points over all points of all samples (pooled, so larger clouds weigh more).
//! * **IoU of a sample**: |predicted AND instructed| / |predicted OR instructed| over its
//!   points; a sample whose prediction and instructed part are both empty scores 1, the
//!   PointNet part-segmentation convention the paper's metrics derive from.
//! * **Part avg IoU**: sample IoUs averaged per part class (mIoU of each part name), then
//!   the mean over part classes, each class weighing the same.
//! * **Object avg IoU**: the same per object category.
//! * **Instance avg IoU**: the plain mean of the sample IoUs (the paper's model-selection
//!   figure).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::GroundingError;

/// The IoU of one sample's predicted mask against its instructed-part mask (see the module
/// note for the empty case).
pub fn sample_iou(predicted: &[bool], instructed: &[bool]) -> Result<f64, GroundingError> {
    if predicted.len() != instructed.len() {
        return Err(GroundingError::Shape(format!(
            "mask lengths differ: predicted {} vs instructed {}",
            predicted.len(),
            instructed.len()
        )));
    }
    let (mut inter, mut union) = (0usize, 0usize);
    for (&p, &t) in predicted.iter().zip(instructed) {
        inter += usize::from(p && t);
        union += usize::from(p || t);
    }
    Ok(if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    })
}

/// Streaming accumulator of the four metrics over evaluated samples.
#[derive(Debug, Default, Clone)]
pub struct GroundingMetrics {
    correct_points: u64,
    total_points: u64,
    iou_sum: f64,
    samples: u64,
    /// part class -> (sum of sample IoUs, samples)
    per_part: BTreeMap<String, (f64, u64)>,
    /// object category -> (sum of sample IoUs, samples)
    per_object: BTreeMap<String, (f64, u64)>,
}

/// The metrics of a finished evaluation, as fractions in [0, 1].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsReport {
    /// correct points over all points of all samples
    pub accuracy: f64,
    /// mean over part classes of each class's mIoU
    pub part_avg_iou: f64,
    /// mean over object categories of each category's mIoU
    pub object_avg_iou: f64,
    /// mean of the sample IoUs
    pub instance_avg_iou: f64,
    /// samples evaluated
    pub samples: u64,
    /// per part class: its mIoU (mean of its samples' IoUs)
    pub part_miou: BTreeMap<String, f64>,
    /// per object category: its mIoU
    pub object_miou: BTreeMap<String, f64>,
}

impl GroundingMetrics {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one sample: its predicted and instructed masks over the same points, the
    /// instructed part's class name and the object's category.
    pub fn add(
        &mut self,
        predicted: &[bool],
        instructed: &[bool],
        part_class: &str,
        object_category: &str,
    ) -> Result<(), GroundingError> {
        let iou = sample_iou(predicted, instructed)?;
        self.correct_points += predicted
            .iter()
            .zip(instructed)
            .filter(|(p, t)| p == t)
            .count() as u64;
        self.total_points += predicted.len() as u64;
        self.iou_sum += iou;
        self.samples += 1;
        let part = self.per_part.entry(part_class.to_owned()).or_default();
        part.0 += iou;
        part.1 += 1;
        let object = self
            .per_object
            .entry(object_category.to_owned())
            .or_default();
        object.0 += iou;
        object.1 += 1;
        Ok(())
    }

    /// The four figures; an empty accumulator is an error rather than a silent 0 or NaN.
    pub fn report(&self) -> Result<MetricsReport, GroundingError> {
        if self.samples == 0 || self.total_points == 0 {
            return Err(GroundingError::Empty("no samples were evaluated".into()));
        }
        let class_means = |groups: &BTreeMap<String, (f64, u64)>| -> BTreeMap<String, f64> {
            groups
                .iter()
                .map(|(name, &(sum, n))| (name.clone(), sum / n as f64))
                .collect()
        };
        let part_miou = class_means(&self.per_part);
        let object_miou = class_means(&self.per_object);
        let mean = |m: &BTreeMap<String, f64>| m.values().sum::<f64>() / m.len() as f64;
        Ok(MetricsReport {
            accuracy: self.correct_points as f64 / self.total_points as f64,
            part_avg_iou: mean(&part_miou),
            object_avg_iou: mean(&object_miou),
            instance_avg_iou: self.iou_sum / self.samples as f64,
            samples: self.samples,
            part_miou,
            object_miou,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask(bits: &str) -> Vec<bool> {
        bits.chars().map(|c| c == '1').collect()
    }

    #[test]
    fn sample_iou_by_hand() {
        // intersection 2 (positions 0, 1), union 4 (0, 1, 2, 3)
        assert_eq!(sample_iou(&mask("11100"), &mask("11010")).unwrap(), 0.5);
        assert_eq!(sample_iou(&mask("0000"), &mask("0000")).unwrap(), 1.0);
        assert_eq!(sample_iou(&mask("1000"), &mask("0000")).unwrap(), 0.0);
        assert!(sample_iou(&mask("10"), &mask("100")).is_err());
    }

    #[test]
    fn four_metrics_by_hand() {
        let mut m = GroundingMetrics::new();
        // sample A: chair/leg, IoU 1/2, 3 of 4 points right
        m.add(&mask("1100"), &mask("1000"), "leg", "chair").unwrap();
        // sample B: chair/back, IoU 1, 4 of 4 right
        m.add(&mask("0011"), &mask("0011"), "back", "chair")
            .unwrap();
        // sample C: table/leg, IoU 0, 2 of 4 right
        m.add(&mask("1000"), &mask("0100"), "leg", "table").unwrap();
        // sample D: table/leg, IoU 1/3 (inter 1, union 3), 6 of 8 right
        m.add(&mask("11000000"), &mask("10100000"), "leg", "table")
            .unwrap();
        let r = m.report().unwrap();
        // accuracy: (3 + 4 + 2 + 6) / (4 + 4 + 4 + 8) = 15 / 20
        assert!((r.accuracy - 0.75).abs() < 1e-12);
        // instance: (1/2 + 1 + 0 + 1/3) / 4
        let instance = (0.5 + 1.0 + 0.0 + 1.0 / 3.0) / 4.0;
        assert!((r.instance_avg_iou - instance).abs() < 1e-12);
        // part: leg mIoU = (1/2 + 0 + 1/3) / 3, back = 1; Part avg = mean of the two
        let leg = (0.5 + 0.0 + 1.0 / 3.0) / 3.0;
        assert!((r.part_miou["leg"] - leg).abs() < 1e-12);
        assert!((r.part_avg_iou - (leg + 1.0) / 2.0).abs() < 1e-12);
        // object: chair = (1/2 + 1) / 2, table = (0 + 1/3) / 2
        let (chair, table) = (0.75, 1.0 / 6.0);
        assert!((r.object_avg_iou - (chair + table) / 2.0).abs() < 1e-12);
        assert_eq!(r.samples, 4);
        // the three IoU averages differ here, so a mix-up of the groupings cannot pass
        assert!((r.part_avg_iou - r.object_avg_iou).abs() > 1e-3);
        assert!((r.part_avg_iou - r.instance_avg_iou).abs() > 1e-3);
    }

    #[test]
    fn empty_report_is_an_error() {
        assert!(GroundingMetrics::new().report().is_err());
    }
}
