//! An exponential moving average of the weights (Polyak averaging), kept beside the network
//! being trained: after optimiser step n, every parameter and every batch-norm running
//! statistic `a` of the average becomes `a ← d_n·a + (1 − d_n)·w`, with `w` the trained
//! network's value and `d_n = min(d, (1 + n) / (10 + n))`, so the first steps do not keep the
//! random initialisation (`d_1` = 2/11). The averaged network is the one validated and saved
//! as the model: a small-batch run's last weights carry the noise of its last steps, the
//! average much less of it.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::prelude::*;

use crate::model::SogmNet;

/// The averaged network and its decay.
#[derive(Clone, Debug)]
pub struct WeightAverage {
    decay: f64,
    model: SogmNet,
}

impl WeightAverage {
    /// Starts the average at `model`'s weights (a copy without autodiff).
    pub fn new(decay: f64, model: &SogmNet) -> Self {
        Self { decay, model: model.valid() }
    }

    /// Resumes from an averaged network saved earlier (on a device without autodiff).
    pub fn resume(decay: f64, averaged: SogmNet) -> Self {
        Self { decay, model: averaged }
    }

    /// The decay (the most weight the past keeps at an update).
    pub fn decay(&self) -> f64 {
        self.decay
    }

    /// The decay applied at the `n`-th update (1-based).
    pub fn decay_at(&self, n: u64) -> f64 {
        self.decay.min((1.0 + n as f64) / (10.0 + n as f64))
    }

    /// Folds in `model`'s weights after the `n`-th optimiser step (1-based).
    pub fn update(&mut self, model: &SogmNet, n: u64) {
        let d = self.decay_at(n);
        let mut current = Collect(Vec::new());
        // `valid` merges the batch-norm statistics' pending update (burn's running state lags
        // one update behind until then), so the average has the current ones
        model.valid().visit(&mut current);
        let mut blend = Blend { d, current: current.0.into_iter() };
        self.model = self.model.clone().map(&mut blend);
        debug_assert!(blend.current.next().is_none(), "the average has fewer tensors than the network");
    }

    /// The averaged network (without autodiff).
    pub fn model(&self) -> &SogmNet {
        &self.model
    }
}

/// Every float parameter and running statistic, flattened, in visiting order. The order, not
/// the parameter ids, pairs them with the average's: a network loaded from a checkpoint keeps
/// the ids of its own construction, so a resumed run's two networks have different ids.
struct Collect(Vec<Tensor<1>>);

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val().without_autodiff();
        let n = t.shape().num_elements();
        self.0.push(t.reshape([n]));
    }
}

/// `a ← d·a + (1 − d)·w` for each parameter of the average, in the same order.
struct Blend {
    d: f64,
    current: std::vec::IntoIter<Tensor<1>>,
}

impl ModuleMapper for Blend {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let w = self.current.next().expect("the network has fewer tensors than its average");
        let d = self.d;
        param.map(|a| {
            let shape = a.shape();
            assert_eq!(shape.num_elements(), w.shape().num_elements(), "the average's tensors are the network's");
            a.mul_scalar(d) + w.reshape(shape).mul_scalar(1.0 - d)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::NetConfig;
    use crate::device::ComputeDevice;

    /// Every float of the network, in visiting order.
    fn values(model: &SogmNet) -> Vec<f32> {
        struct All(Vec<f32>);
        impl ModuleVisitor for All {
            fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
                self.0.extend(param.val().into_data().iter::<f32>());
            }
        }
        let mut all = All(Vec::new());
        model.visit(&mut all);
        all.0
    }

    #[test]
    fn the_average_is_the_recurrence_of_the_weights() {
        // the trained network lives on an autodiff device, as in training
        let device = ComputeDevice::Cpu.burn().unwrap().autodiff();
        let tiny = NetConfig::tiny();
        let w0 = tiny.init(&device).unwrap();
        let mut other = tiny.clone();
        other.seed += 1;
        // w1 has w0's parameter ids with other values; w2 is built apart (ids of its own)
        let w2 = other.init(&device).unwrap();
        let w1_values = values(&w2);
        struct Set(std::vec::IntoIter<f32>);
        impl ModuleMapper for Set {
            fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
                param.map(|t| {
                    let shape = t.shape();
                    let n = shape.num_elements();
                    let v: Vec<f32> = self.0.by_ref().take(n).collect();
                    Tensor::<1>::from_data(TensorData::new(v, [n]), &t.device()).reshape(shape)
                })
            }
        }
        let w1 = w0.clone().map(&mut Set(w1_values.clone().into_iter()));
        assert_eq!(values(&w1), w1_values);
        let mut avg = WeightAverage::new(0.9, &w0);
        assert!((avg.decay_at(1) - 2.0 / 11.0).abs() < 1e-12);
        assert_eq!(avg.decay_at(1000), 0.9);
        let mut apart = avg.clone();
        let (before0, before1) = (values(&w0), values(&w1));
        avg.update(&w1, 1);
        avg.update(&w0, 1000);
        apart.update(&w2, 1);
        apart.update(&w0, 1000);
        assert_eq!(values(&w0), before0, "the update leaves the trained network as it is");
        assert_eq!(values(&w1), before1, "the update leaves the trained network as it is");
        let got = values(avg.model());
        assert_eq!(got, values(apart.model()), "pairs by order, not by id");
        let (a, b) = (values(&w0), w1_values);
        let d1 = 2.0 / 11.0;
        for ((g, x0), x1) in got.iter().zip(&a).zip(&b) {
            let after1 = d1 * f64::from(*x0) + (1.0 - d1) * f64::from(*x1);
            let want = 0.9 * after1 + 0.1 * f64::from(*x0);
            assert!((f64::from(*g) - want).abs() < 1e-5 * (1.0 + want.abs()), "{g} vs {want}");
        }
        assert!(got.len() > 1000 && got.iter().zip(&a).any(|(g, x)| (g - x).abs() > 1e-3));
    }
}
