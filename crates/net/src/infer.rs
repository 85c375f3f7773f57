//! Inference on level-0 clouds: sigmoid SOGMs and 3D labels as host vectors.

use burn::tensor::activation::sigmoid;

use crate::error::Result;
use crate::model::SogmNet;
use crate::pyramid::InputPyramid;
use crate::subsample::Cloud;

/// The network's answer for one cloud.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// Current occupancy probabilities `[3, H, W]` (init head).
    pub now: Vec<f32>,
    /// Future probabilities `[T, 3, H, W]`, step k at t = (k+1)·dt.
    pub future: Vec<f32>,
    /// Predicted label 1..=4 of each level-0 point (argmax of the 3D head + 1).
    pub labels_3d: Vec<u8>,
}

/// Runs `model` (inference mode: call `model.valid()` first when it was trained) on
/// `clouds` as one batch.
pub fn predict_clouds(model: &SogmNet, clouds: &[Cloud]) -> Result<Vec<Prediction>> {
    let pyr = InputPyramid::build(clouds, &model.config)?;
    predict_pyramid(model, &pyr)
}

/// Runs `model` on a built pyramid.
pub fn predict_pyramid(model: &SogmNet, pyr: &InputPyramid) -> Result<Vec<Prediction>> {
    let out = model.forward(pyr)?;
    let b = pyr.batch;
    let now: Vec<f32> = sigmoid(out.sogm_init).into_data().iter::<f32>().collect();
    let future: Vec<f32> = sigmoid(out.sogm_future).into_data().iter::<f32>().collect();
    let labels: Vec<u8> =
        out.logits_3d.argmax(1).into_data().iter::<i64>().map(|c| (c + 1).clamp(1, 4) as u8).collect();
    let (pn, pf) = (now.len() / b, future.len() / b);
    let mut off = 0;
    Ok((0..b)
        .map(|i| {
            let n = pyr.levels[0].lengths[i];
            let p = Prediction {
                now: now[i * pn..(i + 1) * pn].to_vec(),
                future: future[i * pf..(i + 1) * pf].to_vec(),
                labels_3d: labels[off..off + n].to_vec(),
            };
            off += n;
            p
        })
        .collect())
}
