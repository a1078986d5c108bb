//! The trained network in its two forms and the one conversion between them: the trainer's f64 [`F64Network`]
//! (an [`Mlp`] in mapminmax units with its f64 maps) and the estimator's f32 [`HostModel`] (what a blob holds and an
//! MCU runs).

use estimator::{BlobError, Network, Provenance, SensorySet};

use crate::data::MapMinMax;
use crate::network::Mlp;

/// Hidden-unit capacity of the host-side estimator storage (the MCU default is 32; the host takes bigger networks
/// so that sweeps over H are not limited by the firmware's budget).
pub const HOST_MAX_HIDDEN: usize = 64;

/// The estimator network as the trainer holds it: room for any sensory set and up to [`HOST_MAX_HIDDEN`] units.
pub type HostNetwork = Network<{ SensorySet::MAX_INPUTS }, HOST_MAX_HIDDEN>;

/// The estimator model (network + set + provenance) at host capacity.
pub type HostModel = estimator::Model<{ SensorySet::MAX_INPUTS }, HOST_MAX_HIDDEN>;

/// The f64 reference network: the trainer's [`Mlp`] (normalised units) with the training data's f64 mapminmax.
#[derive(Debug, Clone)]
pub struct F64Network {
    /// The network in mapminmax units.
    pub mlp: Mlp,
    /// One map per input (SPEC §6.3).
    pub input_maps: Vec<MapMinMax>,
    /// The target map (rad).
    pub target_map: MapMinMax,
}

impl F64Network {
    /// The f64 estimate (rad) of one sample of physical inputs; `scratch` must have one slot per input.
    pub fn estimate_rad(&self, physical: &[f64], scratch: &mut [f64]) -> f64 {
        for ((out, &x), map) in scratch.iter_mut().zip(physical).zip(&self.input_maps) {
            *out = map.apply(x);
        }
        self.target_map.reverse(self.mlp.forward(scratch))
    }

    /// The f64 network of a decoded f32 model (weights widened to f64): isolates the cost of f32 *arithmetic*,
    /// the weights being the stored f32 ones. Used when only a blob is at hand (`insideout evaluate`).
    pub fn from_network(network: &HostNetwork) -> F64Network {
        let (inputs, hidden) = (network.inputs(), network.hidden());
        let mut params = Vec::with_capacity(hidden * inputs + 2 * hidden + 1);
        for j in 0..hidden {
            let row = network.w1_row(j).expect("row index within the hidden count");
            params.extend(row.iter().map(|&w| f64::from(w)));
        }
        params.extend(network.b1().iter().map(|&b| f64::from(b)));
        params.extend(network.w2().iter().map(|&w| f64::from(w)));
        params.push(f64::from(network.b2()));
        let mlp =
            Mlp::from_params(inputs, hidden, params).expect("the parameter count follows the dimensions");
        let input_maps = network
            .input_min()
            .iter()
            .zip(network.input_max())
            .map(|(&min, &max)| MapMinMax {
                min: f64::from(min),
                max: f64::from(max),
            })
            .collect();
        let (t_min, t_max) = network.target_range_rad();
        F64Network {
            mlp,
            input_maps,
            target_map: MapMinMax {
                min: f64::from(t_min),
                max: f64::from(t_max),
            },
        }
    }
}

impl F64Network {
    /// Narrows the network to f32 and encodes it as a weight blob for `set` with `provenance` and the input filter
    /// it was trained behind; returns the blob and the f32 model decoded back from it (what an MCU loads).
    pub fn encode(
        &self,
        set: SensorySet,
        provenance: &Provenance,
        input_filter: Option<&estimator::InputLowPass>,
    ) -> Result<(Vec<u8>, HostModel), BlobError> {
        let to_f32 = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        let input_min: Vec<f32> = self.input_maps.iter().map(|m| m.min as f32).collect();
        let input_max: Vec<f32> = self.input_maps.iter().map(|m| m.max as f32).collect();
        let mlp = &self.mlp;
        let (w1, b1, w2) = (to_f32(mlp.w1()), to_f32(mlp.b1()), to_f32(mlp.w2()));
        let weights = estimator::NetworkWeights {
            inputs: mlp.inputs,
            hidden: mlp.hidden,
            input_min: &input_min,
            input_max: &input_max,
            target_min_rad: self.target_map.min as f32,
            target_max_rad: self.target_map.max as f32,
            w1: &w1,
            b1: &b1,
            w2: &w2,
            b2: mlp.b2() as f32,
        };
        let mut blob = vec![0_u8; estimator::max_encoded_len(mlp.inputs, mlp.hidden)];
        let len = estimator::encode(set, &weights, provenance, input_filter, &mut blob)?;
        blob.truncate(len);
        let model: HostModel = estimator::decode(&blob)?;
        Ok((blob, model))
    }
}
