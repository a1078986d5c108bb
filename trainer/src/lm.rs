//! Levenberg–Marquardt training in f64 (SPEC §6.7–6.8, decisions §9.17).
//!
//! # The algorithm
//! J is the Jacobian of the network output, in rad, with respect to every parameter, one row per training sample
//! (SPEC §6.8: the rows of [`Mlp::jacobian_row`] times (t_max − t_min)/2), and e = t − y the training errors in rad.
//! Each epoch solves (JᵀJ + μD)·δ = Jᵀe by Cholesky (nalgebra), tries w + δ and accepts it if the training MSE
//! drops; a failed factorisation counts as a rejected step. JᵀJ and Jᵀe are sums over the training samples (§9.17).
//!
//! The record of epoch k describes the weights after k accepted steps (epoch 0 = the initial weights), with their
//! training, validation and test MSE (rad²), the μ that the next step starts from, and the gradient.
//! Stops, checked in this order after each record: training MSE ≤ goal, k = epoch limit, gradient < min_grad,
//! μ > μ_max, validation failures ≥ max_fail (a failure is a validation MSE that does not improve on the best,
//! ties included); and μ > μ_max while retrying a step (the weights are then unchanged and no record is added).
//! The network ends with the weights of the best-validation epoch.
//!
//! # Modes
//! - [`LmMode::TrainLm`] is MATLAB `trainlm` (identity damping; μ ← max(μ·0.1, 1e‑20) on success, μ ← 10μ on
//!   failure).
//! - [`LmMode::Fast`] uses Nielsen's damping update (Madsen, Nielsen & Tingleff 2004, §3.2): with the gain ratio
//!   ρ = (actual SSE decrease)/(decrease predicted by the linear model), μ ← μ·max(1/3, 1 − (2ρ − 1)³) and ν = 2 on
//!   success, μ ← μ·ν and ν ← 2ν on failure; the damping matrix is chosen by [`LmConfig::fast_damping`].
//!
//! # Performance
//! The training set is cut into [`CHUNKS`] fixed chunks (so results do not depend on the thread count), each
//! processed as one task by a small pool whose helpers spin between the epoch's parallel regions (waking a
//! sleeping thread costs more than a region on a VM); the chunks' sums are then added in order. How a chunk sums JᵀJ is the
//! [`JtjEngine`]: [`JtjEngine::Structured`] (the default) sums only the distinct products the Jacobian's structure
//! allows, in tiles held in registers (AVX2 + FMA where the CPU has them, chosen at run time; the portable kernel
//! gives the same bits, see [`kernel`]); [`JtjEngine::Blocked`] builds blocks of [`BLOCK_ROWS`] Jacobian rows and
//! adds their upper-triangular part of JᵀJ with a GEMM (nalgebra → matrixmultiply, whose SIMD kernel may differ
//! across machines). The hidden activations of the accepted trial step are cached, so the Jacobian pass of the next
//! epoch evaluates no tanh; the forward passes run on AVX2 where the CPU has it, with the same bits as without.

use std::fmt;
use std::time::Instant;

pub use estimator::StopReason;
use serde::{Deserialize, Serialize};

use nalgebra::{DMatrix, DMatrixView, DMatrixViewMut, DVector};

use crate::data::TrainingData;
use crate::network::{jacobian_row_from_hidden, Mlp};

pub mod kernel;
mod spin;
pub use kernel::Isa;

/// Fixed number of chunks the training set is cut into for parallel accumulation.
pub const CHUNKS: usize = 4;
/// Jacobian rows per GEMM block ([`JtjEngine::Blocked`]).
pub const BLOCK_ROWS: usize = 256;
/// Samples per block of [`JtjEngine::Structured`].
pub const STRUCTURED_BLOCK_ROWS: usize = 128;
/// Width of a row panel of the upper triangle of JᵀJ.
const PANEL: usize = 32;
/// Lower bound of μ in `trainlm` (SPEC §6.8).
pub const MU_FLOOR: f64 = 1e-20;

/// Which damping update the Levenberg–Marquardt loop uses. Spelled `trainlm` or `fast` (`Display`, `FromStr`,
/// serde).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LmMode {
    /// MATLAB `trainlm` (SPEC §6.7–6.8), for parity with the paper.
    #[default]
    TrainLm,
    /// Nielsen's damping update (Madsen–Nielsen–Tingleff 2004), fewer epochs for the same validation error.
    Fast,
}

impl LmMode {
    /// Both modes.
    pub const ALL: [LmMode; 2] = [LmMode::TrainLm, LmMode::Fast];

    /// `trainlm` or `fast`.
    pub const fn name(self) -> &'static str {
        match self {
            LmMode::TrainLm => "trainlm",
            LmMode::Fast => "fast",
        }
    }
}

impl fmt::Display for LmMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for LmMode {
    type Err = TrainError;

    fn from_str(text: &str) -> Result<LmMode, TrainError> {
        LmMode::ALL
            .into_iter()
            .find(|m| m.name() == text)
            .ok_or(TrainError::InvalidConfig("the LM mode is trainlm or fast"))
    }
}

/// The damping matrix D of the fast mode (measured against each other in `trainer/README.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum FastDamping {
    /// D = I (as `trainlm`); the default.
    #[default]
    Identity,
    /// D = diag(JᵀJ) (Marquardt's scaling; each diagonal entry floored at 1e-12 · its largest entry).
    Marquardt,
}

/// How the gradient tested against `min_gradient` is normalised (SPEC §9.17).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum GradientNorm {
    /// 2‖Jᵀe‖ / N_train, the per-sample mean as in MATLAB (default, §9.17).
    #[default]
    PerSampleMean,
    /// 2‖Jᵀe‖, the un-normalised sum (option, §9.17).
    Sum,
}

/// How the Levenberg–Marquardt engine sums JᵀJ (see the module's Performance notes). Both are f64 with results
/// independent of the thread count; their last bits differ. Spelled by [`JtjEngine::name`] (serde, `FromStr`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum JtjEngine {
    /// `blocked-jtj-1`: blocks of Jacobian rows, upper triangle of JᵀJ by GEMM (the engine until session 7).
    #[serde(rename = "blocked-jtj-1")]
    Blocked,
    /// `structured-jtj-2`: the distinct products of the Jacobian's Kronecker structure, register-tiled kernels.
    #[default]
    #[serde(rename = "structured-jtj-2")]
    Structured,
}

impl JtjEngine {
    /// Both engines.
    pub const ALL: [JtjEngine; 2] = [JtjEngine::Blocked, JtjEngine::Structured];

    /// The name recorded in trial files.
    pub const fn name(self) -> &'static str {
        match self {
            JtjEngine::Blocked => "blocked-jtj-1",
            JtjEngine::Structured => "structured-jtj-2",
        }
    }
}

impl fmt::Display for JtjEngine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for JtjEngine {
    type Err = TrainError;

    fn from_str(text: &str) -> Result<JtjEngine, TrainError> {
        JtjEngine::ALL
            .into_iter()
            .find(|e| e.name() == text)
            .ok_or(TrainError::InvalidConfig(
                "unknown JᵀJ engine (choose blocked-jtj-1 or structured-jtj-2)",
            ))
    }
}

/// The numerical engine of [`train`] under the default [`LmConfig`], recorded in every sweep trial file: changed
/// whenever a change to the LM code can alter a trained weight's bits (summation order, kernels, tanh), so that
/// trials computed by different engines are told apart in reports.
pub const ENGINE: &str = JtjEngine::Structured.name();

/// The engine name given to trial files written before they recorded one (the engine then was not recorded; the
/// LM code may have changed over those trials).
pub const ENGINE_UNRECORDED: &str = "unrecorded";

/// Engines this build knows: both [`JtjEngine`]s and [`ENGINE_UNRECORDED`]. A trial file naming any other was
/// computed by a newer or a modified build.
pub const KNOWN_ENGINES: [&str; 3] = [ENGINE, JtjEngine::Blocked.name(), ENGINE_UNRECORDED];

/// Settings of [`train`]; `Default` is `trainlm` with the paper's settings (SPEC §6.7). Serialised field by field
/// into `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LmConfig {
    /// Damping update.
    pub mode: LmMode,
    /// Epoch limit (SPEC §6.7: 10 000).
    pub epochs: usize,
    /// Initial μ (SPEC §6.7: 1e-3).
    pub mu_initial: f64,
    /// `trainlm`: factor of μ after an accepted step (SPEC §6.7: 0.1).
    pub mu_decrease: f64,
    /// `trainlm`: factor of μ after a rejected step (SPEC §6.7: 10).
    pub mu_increase: f64,
    /// Stop when μ exceeds this (SPEC §6.7: 1e10).
    pub mu_max: f64,
    /// Stop after this many epochs in a row without a validation improvement (SPEC §6.7: 6).
    pub max_validation_failures: usize,
    /// Stop when the gradient falls below this (SPEC §6.7: 1e-7).
    pub min_gradient: f64,
    /// Stop when the training MSE (rad²) is at or below this (SPEC §6.7: goal 0).
    pub goal_mse_rad2: f64,
    /// Normalisation of the gradient.
    pub gradient_norm: GradientNorm,
    /// Damping matrix of [`LmMode::Fast`] (ignored by `trainlm`).
    pub fast_damping: FastDamping,
    /// Worker threads (at most [`CHUNKS`]): `None` takes rayon's count (one a core, or `RAYON_NUM_THREADS`),
    /// `Some(1)` runs on the calling thread. The helpers spin between the epoch's parallel regions.
    pub threads: Option<usize>,
    /// How JᵀJ is summed (reports written before this field read as `blocked-jtj-1`).
    #[serde(default = "engine_of_old_reports")]
    pub jtj: JtjEngine,
}

fn engine_of_old_reports() -> JtjEngine {
    JtjEngine::Blocked
}

impl Default for LmConfig {
    fn default() -> Self {
        LmConfig {
            mode: LmMode::TrainLm,
            epochs: 10_000,
            mu_initial: 1e-3,
            mu_decrease: 0.1,
            mu_increase: 10.0,
            mu_max: 1e10,
            max_validation_failures: 6,
            min_gradient: 1e-7,
            goal_mse_rad2: 0.0,
            gradient_norm: GradientNorm::PerSampleMean,
            fast_damping: FastDamping::Identity,
            threads: None,
            jtj: JtjEngine::default(),
        }
    }
}

/// One epoch of the training curve (one row of `training_curve.csv`, in field order).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// Accepted steps so far (0 = initial weights).
    pub epoch: usize,
    /// Training MSE (rad²).
    pub train_mse_rad2: f64,
    /// Validation MSE (rad²).
    pub validation_mse_rad2: f64,
    /// Test MSE (rad²).
    pub test_mse_rad2: f64,
    /// μ the next step starts from.
    pub mu: f64,
    /// Gradient as selected by [`LmConfig::gradient_norm`].
    pub gradient: f64,
}

/// The result of [`train`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrainOutcome {
    /// Epochs run (index of the last record).
    pub epochs: usize,
    /// Epoch of the best validation MSE (its weights are returned).
    pub best_epoch: usize,
    /// Why training stopped.
    pub stop_reason: StopReason,
    /// Best validation MSE (rad²).
    pub best_validation_mse_rad2: f64,
    /// Training MSE at the best epoch (rad²).
    pub train_mse_rad2_at_best: f64,
    /// Test MSE at the best epoch (rad²).
    pub test_mse_rad2_at_best: f64,
    /// Every epoch's record.
    pub curve: Vec<EpochRecord>,
    /// Wall time of the training (s).
    pub seconds: f64,
}

/// Errors of [`train`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum TrainError {
    /// The network's input count differs from the data's.
    InputMismatch {
        /// Inputs of the network.
        network: usize,
        /// Inputs of the data.
        data: usize,
    },
    /// The network's parameter vector has the wrong length.
    ParamCount {
        /// Expected length.
        expected: usize,
        /// Actual length.
        actual: usize,
    },
    /// A setting is out of range.
    InvalidConfig(&'static str),
    /// A network weight is not finite before training.
    NonFiniteWeights,
    /// The fit diverged: an MSE or JᵀJ became non-finite.
    Diverged {
        /// Epoch at which it happened.
        epoch: usize,
        /// Training MSE then (rad²).
        train_mse_rad2: f64,
        /// Validation MSE then (rad²).
        validation_mse_rad2: f64,
    },
    /// The worker thread pool could not be built.
    ThreadPool(String),
}

impl fmt::Display for TrainError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TrainError::InputMismatch { network, data } => {
                write!(f, "the network has {network} inputs but the data has {data}")
            }
            TrainError::ParamCount { expected, actual } => {
                write!(
                    f,
                    "the network should have {expected} parameters but has {actual}"
                )
            }
            TrainError::InvalidConfig(what) => write!(f, "invalid training setting: {what}"),
            TrainError::NonFiniteWeights => write!(f, "the initial network weights are not all finite"),
            TrainError::Diverged {
                epoch,
                train_mse_rad2,
                validation_mse_rad2,
            } => write!(
                f,
                "training diverged at epoch {epoch} (training MSE {train_mse_rad2} rad², validation MSE \
                 {validation_mse_rad2} rad²)"
            ),
            TrainError::ThreadPool(e) => write!(f, "cannot build the training thread pool: {e}"),
        }
    }
}

impl std::error::Error for TrainError {}

/// The μ update rule, separated from the training loop so it can be followed step by step.
#[derive(Debug, Clone, PartialEq)]
pub struct Damping {
    mode: LmMode,
    mu: f64,
    nu: f64,
    mu_decrease: f64,
    mu_increase: f64,
    mu_max: f64,
}

impl Damping {
    /// The rule selected by `config`, starting at `config.mu_initial`.
    pub fn new(config: &LmConfig) -> Self {
        Damping {
            mode: config.mode,
            mu: config.mu_initial,
            nu: 2.0,
            mu_decrease: config.mu_decrease,
            mu_increase: config.mu_increase,
            mu_max: config.mu_max,
        }
    }

    /// Current μ.
    pub fn mu(&self) -> f64 {
        self.mu
    }

    /// After an accepted step with gain ratio ρ (actual / predicted decrease; ignored by `trainlm`).
    pub fn accept(&mut self, gain_ratio: f64) {
        match self.mode {
            LmMode::TrainLm => self.mu = (self.mu * self.mu_decrease).max(MU_FLOOR), // SPEC §6.8
            LmMode::Fast => {
                let rho = if gain_ratio.is_finite() { gain_ratio } else { 0.0 };
                let factor = (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                self.mu = (self.mu * factor).max(MU_FLOOR);
                self.nu = 2.0;
            }
        }
    }

    /// After a rejected step (the MSE did not drop, or JᵀJ + μD could not be factorised).
    pub fn reject(&mut self) {
        match self.mode {
            LmMode::TrainLm => self.mu *= self.mu_increase, // SPEC §6.8
            LmMode::Fast => {
                self.mu *= self.nu;
                self.nu *= 2.0;
            }
        }
    }

    /// μ > μ_max: no more retries.
    pub fn exhausted(&self) -> bool {
        self.mu > self.mu_max
    }
}

/// A data set gathered contiguously: inputs row-major n × R and column by column, normalised targets.
struct Set {
    x: Vec<f64>,
    columns: Vec<f64>,
    t: Vec<f64>,
}

impl Set {
    fn gather(data: &TrainingData, indices: &[usize]) -> Set {
        let r = data.input_count();
        let mut x = Vec::with_capacity(indices.len() * r);
        let mut t = Vec::with_capacity(indices.len());
        for &k in indices {
            x.extend_from_slice(data.sample(k));
            t.push(data.targets_normalised()[k]);
        }
        let n = indices.len();
        let columns = (0..r)
            .flat_map(|i| (0..n).map(move |k| (i, k)))
            .map(|(i, k)| x[k * r + i])
            .collect();
        Set { x, columns, t }
    }

    fn len(&self) -> usize {
        self.t.len()
    }
}

/// Per-chunk buffers, allocated once per training.
struct Chunk {
    start: usize,
    len: usize,
    work: ChunkWork,
    sse: f64,
    hidden: Vec<f64>,
    hidden_trial: Vec<f64>,
}

/// A chunk's JᵀJ buffers, by engine.
enum ChunkWork {
    Blocked {
        jblock: Vec<f64>,
        jtj: DMatrix<f64>,
        jte: Vec<f64>,
    },
    Structured {
        /// x̃_a·x̃_b of every sample of the chunk (they do not change between epochs).
        input_pairs: Vec<f64>,
        block: kernel::Block,
        sums: kernel::Sums,
    },
}

enum Exec {
    Sequential,
    Spin(spin::SpinPool),
}

impl Exec {
    fn new(threads: Option<usize>) -> Result<Exec, TrainError> {
        let threads = match threads {
            // rayon's count: one a core, or RAYON_NUM_THREADS.
            None => rayon::current_num_threads().min(CHUNKS),
            Some(0) => return Err(TrainError::InvalidConfig("threads must be ≥ 1")),
            Some(n) => n.min(CHUNKS),
        };
        if threads == 1 {
            return Ok(Exec::Sequential);
        }
        spin::SpinPool::new(threads)
            .map(Exec::Spin)
            .map_err(|e| TrainError::ThreadPool(e.to_string()))
    }

    fn for_each<T: Send>(&self, items: &mut [T], f: impl Fn(&mut T) + Sync + Send) {
        match self {
            Exec::Sequential => items.iter_mut().for_each(f),
            Exec::Spin(pool) => {
                let items = spin::Items::new(items);
                // SAFETY: the pool runs each index once.
                pool.run(items.len(), &|i| f(unsafe { items.get(i) }));
            }
        }
    }
}

/// The numerical engine: sums JᵀJ, Jᵀe and SSE over the training set, and evaluates trial weights.
pub struct Engine {
    inputs: usize,
    hidden: usize,
    params: usize,
    scale_rad: f64,
    train: Set,
    validation: Set,
    test: Set,
    chunks: Vec<Chunk>,
    exec: Exec,
    isa: Isa,
    shape: kernel::Shape,
    /// The chunks' structured sums, added in chunk order.
    total: Option<kernel::Sums>,
    /// JᵀJ (upper triangle valid, column-major P × P).
    jtj: DMatrix<f64>,
    /// Jᵀe (P).
    jte: Vec<f64>,
}

impl Engine {
    /// Buffers for a network of `hidden` units on `data`, with `threads` as in [`LmConfig::threads`], summing
    /// JᵀJ by the default [`JtjEngine`].
    pub fn new(data: &TrainingData, hidden: usize, threads: Option<usize>) -> Result<Engine, TrainError> {
        Engine::with_jtj(data, hidden, threads, JtjEngine::default())
    }

    /// As [`new`](Self::new), summing JᵀJ by `jtj`.
    pub fn with_jtj(
        data: &TrainingData,
        hidden: usize,
        threads: Option<usize>,
        jtj: JtjEngine,
    ) -> Result<Engine, TrainError> {
        Engine::with_isa(data, hidden, threads, jtj, Isa::detect())
    }

    /// As [`with_jtj`](Self::with_jtj) on the kernels of `isa`, which must run on this CPU (tests and benchmarks
    /// compare kernels with it).
    ///
    /// # Panics
    /// If this CPU lacks `isa`.
    pub fn with_isa(
        data: &TrainingData,
        hidden: usize,
        threads: Option<usize>,
        jtj: JtjEngine,
        isa: Isa,
    ) -> Result<Engine, TrainError> {
        assert!(
            isa.runs_here(),
            "this CPU lacks the instructions of {}",
            isa.name()
        );
        let inputs = data.input_count();
        let params = Mlp::param_count_for(inputs, hidden);
        let shape = kernel::Shape::new(inputs, hidden);
        let split = data.split();
        let train = Set::gather(data, &split.train);
        let n = train.len();
        let chunks = (0..CHUNKS)
            .map(|c| {
                let start = n * c / CHUNKS;
                let len = n * (c + 1) / CHUNKS - start;
                let work = match jtj {
                    JtjEngine::Blocked => ChunkWork::Blocked {
                        jblock: vec![0.0; BLOCK_ROWS * params],
                        jtj: DMatrix::zeros(params, params),
                        jte: vec![0.0; params],
                    },
                    JtjEngine::Structured => ChunkWork::Structured {
                        input_pairs: kernel::input_pairs(
                            &shape,
                            &train.x[start * inputs..(start + len) * inputs],
                        ),
                        block: kernel::Block::new(&shape, STRUCTURED_BLOCK_ROWS),
                        sums: kernel::Sums::new(&shape),
                    },
                };
                Chunk {
                    start,
                    len,
                    work,
                    sse: 0.0,
                    hidden: vec![0.0; len * hidden],
                    hidden_trial: vec![0.0; len * hidden],
                }
            })
            .collect();
        Ok(Engine {
            inputs,
            hidden,
            params,
            scale_rad: data.target_half_range_rad(),
            train,
            validation: Set::gather(data, &split.validation),
            test: Set::gather(data, &split.test),
            chunks,
            exec: Exec::new(threads)?,
            isa,
            shape,
            total: (jtj == JtjEngine::Structured).then(|| kernel::Sums::new(&shape)),
            jtj: DMatrix::zeros(params, params),
            jte: vec![0.0; params],
        })
    }

    /// The instruction set the kernels run on.
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Number of training samples.
    pub fn train_len(&self) -> usize {
        self.train.len()
    }

    /// Training SSE (rad²) of `params`; caches the hidden activations as the trial's.
    pub fn trial_sse(&mut self, params: &[f64]) -> f64 {
        let (sizes, s, isa) = ((self.inputs, self.hidden), self.scale_rad, self.isa);
        let train = &self.train;
        self.exec.for_each(&mut self.chunks, |c| {
            let set = kernel::Columns {
                columns: &train.columns,
                stride: train.len(),
                start: c.start,
                t: &train.t[c.start..c.start + c.len],
            };
            c.sse = kernel::forward_sse(isa, params, sizes, set, s, Some(&mut c.hidden_trial));
        });
        self.chunks.iter().map(|c| c.sse).sum()
    }

    /// Makes the last trial's hidden activations the current ones (after accepting its weights).
    pub fn accept_trial(&mut self) {
        for c in &mut self.chunks {
            std::mem::swap(&mut c.hidden, &mut c.hidden_trial);
        }
    }

    /// Sums JᵀJ, Jᵀe and the SSE (rad²) at `params`, which must be the weights of the current hidden cache
    /// (the last accepted trial). Returns the SSE.
    pub fn accumulate(&mut self, params: &[f64]) -> f64 {
        let (r, h, p, s, isa) = (self.inputs, self.hidden, self.params, self.scale_rad, self.isa);
        let shape = self.shape;
        let train = &self.train;
        self.exec.for_each(&mut self.chunks, |c| {
            let (a, b) = (c.start, c.start + c.len);
            match &mut c.work {
                ChunkWork::Structured {
                    input_pairs,
                    block,
                    sums,
                } => {
                    let data = kernel::ChunkData {
                        input_pairs,
                        columns: &train.columns[a..],
                        column_stride: train.len(),
                        t: &train.t[a..b],
                        hidden: &c.hidden,
                    };
                    kernel::accumulate_chunk(isa, &shape, params, s, data, block, sums);
                    c.sse = sums.sse;
                }
                ChunkWork::Blocked { jblock, jtj, jte } => {
                    c.sse = accumulate_blocked(
                        params,
                        (r, h, p, s),
                        &train.x[a * r..b * r],
                        &train.t[a..b],
                        &c.hidden,
                        jblock,
                        jtj,
                        jte,
                    );
                }
            }
        });
        self.jtj.fill(0.0);
        self.jte.fill(0.0);
        let mut sse = 0.0;
        if let Some(total) = &mut self.total {
            total.clear();
            for c in &self.chunks {
                if let ChunkWork::Structured { sums, .. } = &c.work {
                    total.add(sums);
                }
            }
            sse = total.sse;
            let w2 = &params[h * (r + 1)..h * (r + 2)];
            total.assemble(&shape, w2, s, self.jtj.as_mut_slice(), &mut self.jte);
        } else {
            for c in &self.chunks {
                if let ChunkWork::Blocked { jtj, jte, .. } = &c.work {
                    self.jtj += jtj;
                    for (g, &v) in self.jte.iter_mut().zip(jte.iter()) {
                        *g += v;
                    }
                }
                sse += c.sse;
            }
        }
        sse
    }

    /// JᵀJ from the last [`accumulate`](Self::accumulate) (upper triangle valid).
    pub fn jtj_upper(&self) -> &DMatrix<f64> {
        &self.jtj
    }

    /// Jᵀe from the last [`accumulate`](Self::accumulate).
    pub fn jte(&self) -> &[f64] {
        &self.jte
    }

    /// Validation and test SSE (rad²) of `params`.
    pub fn validation_test_sse(&self, params: &[f64]) -> (f64, f64) {
        let (sizes, s, isa) = ((self.inputs, self.hidden), self.scale_rad, self.isa);
        let sse = |set: &Set| {
            let columns = kernel::Columns {
                columns: &set.columns,
                stride: set.len(),
                start: 0,
                t: &set.t,
            };
            kernel::forward_sse(isa, params, sizes, columns, s, None)
        };
        let mut sets = [(&self.validation, 0.0), (&self.test, 0.0)];
        self.exec.for_each(&mut sets, |(set, out)| *out = sse(set));
        (sets[0].1, sets[1].1)
    }

    /// Solves (JᵀJ + μD)·δ = Jᵀe by Cholesky; `None` if the matrix is not positive definite.
    /// `diagonal` holds D's diagonal (`None`: identity).
    pub fn solve(&self, mu: f64, diagonal: Option<&[f64]>) -> Option<DVector<f64>> {
        let p = self.params;
        // The factorisation and nalgebra's solves read the lower triangle only.
        let mut m = DMatrix::zeros(p, p);
        let (upper, lower) = (self.jtj.as_slice(), m.as_mut_slice());
        for q in 0..p {
            for (i, slot) in lower[q * p..(q + 1) * p].iter_mut().enumerate().skip(q) {
                *slot = upper[i * p + q];
            }
            lower[q * p + q] += mu * diagonal.map_or(1.0, |d| d[q]);
        }
        if !cholesky_lower_in_place(self.isa, m.as_mut_slice(), p) {
            return None;
        }
        let chol = nalgebra::Cholesky::pack_dirty(m);
        let mut delta = DVector::from_column_slice(&self.jte);
        chol.solve_mut(&mut delta);
        delta.iter().all(|v| v.is_finite()).then_some(delta)
    }
}

/// Factors the symmetric `n × n` matrix `a` (column-major, lower triangle read) as L·Lᵀ in place, L in the lower
/// triangle; `false` if it is not positive definite. The arithmetic is nalgebra's `Cholesky::new` step for step
/// (column j takes −L[j, k]·column k for k = 0, 1, … in order, unfused, then its square root and divisions), in
/// loops that vectorise (in the widest registers of `isa`): the same bits, so nalgebra's triangular solves can use
/// the factor.
fn cholesky_lower_in_place(isa: Isa, a: &mut [f64], n: usize) -> bool {
    assert_eq!(a.len(), n * n);
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Isa::Avx512` is only chosen on CPUs with AVX-512F (and AVX2, FMA).
        Isa::Avx512 => unsafe { cholesky_avx512(a, n) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Isa::Avx2Fma` is only chosen on CPUs with AVX2 and FMA.
        Isa::Avx2Fma => unsafe { cholesky_avx2(a, n) },
        _ => cholesky_body(a, n),
    }
}

#[cfg(target_arch = "x86_64")]
kernel::with_features!("avx512f,avx2,fma", fn cholesky_avx512(a: &mut [f64], n: usize) -> bool = cholesky_body(a, n));

#[cfg(target_arch = "x86_64")]
kernel::with_features!("avx2,fma", fn cholesky_avx2(a: &mut [f64], n: usize) -> bool = cholesky_body(a, n));

#[inline(always)]
fn cholesky_body(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut i0 = j;
        while i0 + 32 <= n {
            column_update::<32>(a, n, j, i0);
            i0 += 32;
        }
        while i0 + 8 <= n {
            column_update::<8>(a, n, j, i0);
            i0 += 8;
        }
        while i0 < n {
            column_update::<1>(a, n, j, i0);
            i0 += 1;
        }
        let diagonal = a[j * n + j];
        // nalgebra's test: zero, negative or NaN has no square root.
        if diagonal.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return false;
        }
        let root = diagonal.sqrt();
        a[j * n + j] = root;
        for y in &mut a[j * n + j + 1..(j + 1) * n] {
            *y /= root;
        }
    }
    true
}

/// Rows `i0..i0 + R` of column j: A[i, j] + Σ_k (−L[j, k])·L[i, k], k = 0, 1, … < j in order, unfused, the rows
/// held in registers.
#[inline(always)]
fn column_update<const R: usize>(a: &mut [f64], n: usize, j: usize, i0: usize) {
    let mut acc: [f64; R] = a[j * n + i0..j * n + i0 + R].try_into().expect("R rows");
    for k in 0..j {
        let factor = -a[k * n + j];
        let from: &[f64; R] = a[k * n + i0..k * n + i0 + R].try_into().expect("R rows");
        for (y, &x) in acc.iter_mut().zip(from) {
            *y += factor * x;
        }
    }
    a[j * n + i0..j * n + i0 + R].copy_from_slice(&acc);
}

/// [`JtjEngine::Blocked`]: sums a chunk's JᵀJ (upper triangle), Jᵀe and SSE; `sizes` = (R, H, P, scale), `hidden`
/// unit by unit.
#[allow(clippy::too_many_arguments)]
fn accumulate_blocked(
    params: &[f64],
    sizes: (usize, usize, usize, f64),
    x: &[f64],
    t: &[f64],
    hidden: &[f64],
    jblock: &mut [f64],
    jtj: &mut DMatrix<f64>,
    jte: &mut [f64],
) -> f64 {
    let (r, h, p, s) = sizes;
    let len = t.len();
    jtj.fill(0.0);
    jte.fill(0.0);
    let mut hk = vec![0.0; h];
    let mut sse = 0.0;
    let mut k0 = 0;
    while k0 < len {
        let rows = BLOCK_ROWS.min(len - k0);
        for b in 0..rows {
            let k = k0 + b;
            for (j, v) in hk.iter_mut().enumerate() {
                *v = hidden[j * len + k];
            }
            let row = &mut jblock[b * p..(b + 1) * p];
            let y = jacobian_row_from_hidden(params, r, h, &x[k * r..(k + 1) * r], &hk, s, row);
            let e = s * (t[k] - y);
            sse += e * e;
            for (g, &j) in jte.iter_mut().zip(row.iter()) {
                *g += j * e;
            }
        }
        add_upper_jtj(&jblock[..rows * p], rows, p, jtj);
        k0 += rows;
    }
    sse
}

/// Adds the upper triangle (by row panels) of JᵀJ of a block of `rows` row-major Jacobian rows to `jtj`.
fn add_upper_jtj(block: &[f64], rows: usize, p: usize, jtj: &mut DMatrix<f64>) {
    // Jᵀ (P × rows) is the block read column-major; J (rows × P) the block read with row stride P.
    let jt = DMatrixView::from_slice(block, p, rows);
    let j = DMatrixView::from_slice_with_strides(block, rows, p, p, 1);
    let mut p0 = 0;
    while p0 < p {
        let width = PANEL.min(p - p0);
        let mut c: DMatrixViewMut<f64> = jtj.view_mut((p0, p0), (width, p - p0));
        c.gemm(1.0, &jt.rows(p0, width), &j.columns(p0, p - p0), 1.0);
        p0 += width;
    }
}

fn gradient_of(jte: &[f64], n_train: usize, norm: GradientNorm) -> f64 {
    let g = 2.0 * jte.iter().map(|v| v * v).sum::<f64>().sqrt();
    match norm {
        GradientNorm::PerSampleMean => g / n_train as f64, // SPEC §9.17
        GradientNorm::Sum => g,
    }
}

fn validate_config(config: &LmConfig) -> Result<(), TrainError> {
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !positive(config.mu_initial) {
        return Err(TrainError::InvalidConfig("mu_initial must be finite and > 0"));
    }
    if !(positive(config.mu_decrease) && config.mu_decrease < 1.0) {
        return Err(TrainError::InvalidConfig("mu_decrease must be in (0, 1)"));
    }
    if !(config.mu_increase.is_finite() && config.mu_increase > 1.0) {
        return Err(TrainError::InvalidConfig("mu_increase must be finite and > 1"));
    }
    if config.mu_max.is_nan() {
        return Err(TrainError::InvalidConfig("mu_max must not be NaN"));
    }
    if config.min_gradient.is_nan() || config.goal_mse_rad2.is_nan() {
        return Err(TrainError::InvalidConfig("min_gradient and goal must not be NaN"));
    }
    Ok(())
}

/// Trains `net` on `data` by Levenberg–Marquardt; `net` ends holding the best-validation weights.
///
/// `on_epoch` is called with each epoch's record (epoch 0 = the initial weights) as soon as it is known.
pub fn train(
    net: &mut Mlp,
    data: &TrainingData,
    config: &LmConfig,
    on_epoch: &mut dyn FnMut(&EpochRecord),
) -> Result<TrainOutcome, TrainError> {
    let started = Instant::now();
    validate_config(config)?;
    if net.inputs != data.input_count() {
        return Err(TrainError::InputMismatch {
            network: net.inputs,
            data: data.input_count(),
        });
    }
    if net.params.len() != net.param_count() {
        return Err(TrainError::ParamCount {
            expected: net.param_count(),
            actual: net.params.len(),
        });
    }
    if !net.params.iter().all(|v| v.is_finite()) {
        return Err(TrainError::NonFiniteWeights);
    }
    let mut engine = Engine::with_jtj(data, net.hidden, config.threads, config.jtj)?;
    let n_train = engine.train_len();
    let n_val = data.split().validation.len();
    let n_test = data.split().test.len();
    let p = net.param_count();

    let mut params = net.params.clone();
    let mut trial = vec![0.0; p];
    let mut damping = Damping::new(config);
    let mut diagonal = vec![1.0; p];
    let mut best = params.clone();
    let mut best_record: Option<EpochRecord> = None;
    let mut failures = 0usize;
    let mut curve = Vec::new();

    engine.trial_sse(&params);
    engine.accept_trial();
    let mut epoch = 0usize;
    let stop_reason = loop {
        let sse = engine.accumulate(&params);
        let (val_sse, test_sse) = engine.validation_test_sse(&params);
        let record = EpochRecord {
            epoch,
            train_mse_rad2: sse / n_train as f64,
            validation_mse_rad2: val_sse / n_val as f64,
            test_mse_rad2: test_sse / n_test as f64,
            mu: damping.mu(),
            gradient: gradient_of(engine.jte(), n_train, config.gradient_norm),
        };
        let jtj_finite = engine.jtj_upper().iter().all(|v| v.is_finite());
        if !(record.train_mse_rad2.is_finite() && record.validation_mse_rad2.is_finite() && jtj_finite) {
            return Err(TrainError::Diverged {
                epoch,
                train_mse_rad2: record.train_mse_rad2,
                validation_mse_rad2: record.validation_mse_rad2,
            });
        }
        match best_record {
            Some(b) if record.validation_mse_rad2 >= b.validation_mse_rad2 => failures += 1,
            _ => {
                best.copy_from_slice(&params);
                best_record = Some(record);
                failures = 0;
            }
        }
        on_epoch(&record);
        curve.push(record);

        if record.train_mse_rad2 <= config.goal_mse_rad2 {
            break StopReason::Goal;
        }
        if epoch >= config.epochs {
            break StopReason::EpochLimit;
        }
        if record.gradient < config.min_gradient {
            break StopReason::MinGradient;
        }
        if damping.exhausted() {
            break StopReason::MuMax;
        }
        if failures >= config.max_validation_failures {
            break StopReason::ValidationFail;
        }

        if config.mode == LmMode::Fast && config.fast_damping == FastDamping::Marquardt {
            let jtj = engine.jtj_upper();
            let largest = (0..p).map(|i| jtj[(i, i)]).fold(0.0f64, f64::max);
            let floor = (largest * 1e-12).max(f64::MIN_POSITIVE);
            for (i, d) in diagonal.iter_mut().enumerate() {
                *d = jtj[(i, i)].max(floor);
            }
        }
        let d = (config.mode == LmMode::Fast && config.fast_damping == FastDamping::Marquardt)
            .then_some(diagonal.as_slice());
        let accepted = loop {
            let mu = damping.mu();
            if let Some(delta) = engine.solve(mu, d) {
                for ((t, &w), &dw) in trial.iter_mut().zip(&params).zip(delta.iter()) {
                    *t = w + dw;
                }
                let trial_sse = engine.trial_sse(&trial);
                if trial_sse < sse {
                    // Predicted decrease of the linear model: δᵀ(Jᵀe + μDδ).
                    let predicted: f64 = delta
                        .iter()
                        .zip(engine.jte())
                        .enumerate()
                        .map(|(i, (&dw, &g))| dw * (g + mu * d.map_or(1.0, |d| d[i]) * dw))
                        .sum();
                    damping.accept((sse - trial_sse) / predicted);
                    break true;
                }
            }
            damping.reject();
            if damping.exhausted() {
                break false;
            }
        };
        if !accepted {
            break StopReason::MuMax;
        }
        std::mem::swap(&mut params, &mut trial);
        engine.accept_trial();
        epoch += 1;
    };

    let best_record = best_record.expect("epoch 0 is always recorded");
    net.params.copy_from_slice(&best);
    Ok(TrainOutcome {
        epochs: epoch,
        best_epoch: best_record.epoch,
        stop_reason,
        best_validation_mse_rad2: best_record.validation_mse_rad2,
        train_mse_rad2_at_best: best_record.train_mse_rad2,
        test_mse_rad2_at_best: best_record.test_mse_rad2,
        curve,
        seconds: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests;
