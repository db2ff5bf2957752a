//! Checkpoint averaging: the element-wise mean of several actors' weights
//! (stochastic weight averaging, Izmailov et al. 2018; "model soups",
//! Wortsman et al. 2022). Snapshots of one PPO run a few hundred
//! iterations apart lie in one basin, and their mean is often a better
//! policy than any of them (policy_models/paper_cpu/README.md measures it
//! on the course). Only models with one contract can be averaged: the
//! mean of two actors that read different observations or whose actions
//! mean different things is no model at all.

use crate::{ActorWeights, ModelInfo};

/// Why a set of models cannot be averaged; the model (0-based, in the
/// order given) and the first difference are named.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AverageError {
    /// Fewer than two models.
    #[error("averaging needs two or more models, got {0}")]
    TooFew(usize),
    /// A model's contract (metadata) differs from the first's.
    #[error("model {index} has another contract than model 0: {difference}")]
    Contract {
        /// The model.
        index: usize,
        /// The first differing field.
        difference: String,
    },
    /// A model lacks a tensor the first has, or has it in another shape.
    #[error("model {index}: tensor {name} {reason}")]
    Tensor {
        /// The model.
        index: usize,
        /// The tensor.
        name: String,
        /// What differs.
        reason: String,
    },
    /// A weight is NaN or infinite: the mean would be too.
    #[error("model {index}: tensor {name} holds a non-finite value")]
    NonFinite {
        /// The model.
        index: usize,
        /// The tensor.
        name: String,
    },
}

/// The element-wise mean of `models`' weights, with their shared contract.
pub fn average(models: &[(ActorWeights, ModelInfo)]) -> Result<(ActorWeights, ModelInfo), AverageError> {
    let [(first, info), ..] = models else { return Err(AverageError::TooFew(0)) };
    if models.len() < 2 {
        return Err(AverageError::TooFew(models.len()));
    }
    for (index, (_, other)) in models.iter().enumerate().skip(1) {
        if other != info {
            return Err(AverageError::Contract { index, difference: first_difference(info, other) });
        }
    }
    let mut mean = first.clone();
    for tensor in &mut mean.tensors {
        let mut sum = vec![0f64; tensor.data.len()];
        for (index, (weights, _)) in models.iter().enumerate() {
            let other = weights.get(&tensor.name).ok_or_else(|| AverageError::Tensor { index, name: tensor.name.clone(), reason: "is missing".into() })?;
            if other.shape != tensor.shape {
                return Err(AverageError::Tensor { index, name: tensor.name.clone(), reason: format!("is {:?}, model 0's {:?}", other.shape, tensor.shape) });
            }
            if other.data.iter().any(|v| !v.is_finite()) {
                return Err(AverageError::NonFinite { index, name: tensor.name.clone() });
            }
            sum.iter_mut().zip(&other.data).for_each(|(s, v)| *s += *v as f64);
        }
        // Summed in f64 so that the mean of N copies of a weight is that weight.
        tensor.data = sum.iter().map(|s| (s / models.len() as f64) as f32).collect();
    }
    Ok((mean, info.clone()))
}

/// The first field in which two contracts differ, for the error.
fn first_difference(a: &ModelInfo, b: &ModelInfo) -> String {
    let (a, b) = (a.to_props(), b.to_props());
    a.iter().zip(&b).find(|(x, y)| x != y).map(|((key, x), (_, y))| format!("{key} is {y}, not {x}")).unwrap_or_else(|| "their metadata".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn standard(weights: ActorWeights) -> (ActorWeights, ModelInfo) {
        (weights, ModelInfo::standard())
    }

    #[test]
    fn the_mean_is_element_wise_and_keeps_names_shapes_and_contract() {
        let (a, b) = (ActorWeights::random(1), ActorWeights::random(2));
        let (mean, info) = average(&[standard(a.clone()), standard(b.clone())]).unwrap();
        assert_eq!(info, ModelInfo::standard());
        assert_eq!(mean.tensors.len(), a.tensors.len());
        for ((m, x), y) in mean.tensors.iter().zip(&a.tensors).zip(&b.tensors) {
            assert_eq!((&m.name, &m.shape), (&x.name, &x.shape));
            for ((m, x), y) in m.data.iter().zip(&x.data).zip(&y.data) {
                assert!((m - (x + y) / 2.0).abs() <= 1e-7, "{m} vs ({x} + {y}) / 2");
            }
        }
    }

    #[test]
    fn copies_of_one_model_average_to_it_exactly() {
        let a = ActorWeights::random(3);
        let (mean, _) = average(&[standard(a.clone()), standard(a.clone()), standard(a.clone())]).unwrap();
        assert_eq!(mean, a);
    }

    #[test]
    fn fewer_than_two_models_are_refused() {
        assert_eq!(average(&[]), Err(AverageError::TooFew(0)));
        assert_eq!(average(&[standard(ActorWeights::random(1))]), Err(AverageError::TooFew(1)));
    }

    #[test]
    fn another_contract_is_refused_naming_the_key() {
        let mut clipped = ModelInfo::standard();
        clipped.action_clip = 2.0;
        let err = average(&[standard(ActorWeights::random(1)), (ActorWeights::random(2), clipped)]).unwrap_err();
        let AverageError::Contract { index: 1, difference } = &err else { panic!("{err}") };
        assert!(difference.contains("action_clip"), "{difference}");
    }

    #[test]
    fn a_missing_or_reshaped_or_non_finite_tensor_is_refused() {
        let mut missing = ActorWeights::random(2);
        missing.tensors.retain(|t| t.name != "mlp.3.bias");
        assert!(matches!(average(&[standard(ActorWeights::random(1)), standard(missing)]), Err(AverageError::Tensor { index: 1, ref name, .. }) if name == "mlp.3.bias"));
        let mut reshaped = ActorWeights::random(2);
        reshaped.tensors[0].shape = vec![1];
        assert!(matches!(average(&[standard(ActorWeights::random(1)), standard(reshaped)]), Err(AverageError::Tensor { index: 1, .. })));
        let mut nan = ActorWeights::random(2);
        nan.tensors[4].data[7] = f32::NAN;
        assert!(matches!(average(&[standard(ActorWeights::random(1)), standard(nan)]), Err(AverageError::NonFinite { index: 1, .. })));
    }
}
