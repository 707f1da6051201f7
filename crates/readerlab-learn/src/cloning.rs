//! Behaviour-cloning pre-training of a policy (docs/algorithm.md, Training loop, step 1), shared by
//! READER and RDPGfD: both have the same policy network and mean map.

use rand::Rng;
use readerlab_nn::{Adam, Float, Policy};

use crate::episode::Episode;
use crate::normalize::ObservationNorm;
use crate::shared::{MeanMap, gather_padded, resize};

/// The padded minibatch of a cloning step.
#[derive(Clone, Debug, Default)]
pub struct CloningBatch<F> {
    observations: Vec<F>,
    taken: Vec<F>,
    steps: Vec<usize>,
    mu: Vec<F>,
    d_mu: Vec<F>,
}

/// One epoch over the demonstrations: minibatches of `batch_size` episodes in a shuffled order
/// (drawn from `rng`), the loss the mean squared error `|μ(X_t) − a_t|²` over their steps, full
/// BPTT, one `optimizer` step per minibatch. `sizes` = (observation size, action size, batch
/// size). Returns the epoch's mean loss.
pub fn behaviour_cloning_epoch<F: Float, R: Rng + ?Sized>(
    policy: &mut Policy<F>,
    (mean_map, norm): (&MeanMap, &ObservationNorm),
    sizes: (usize, usize, usize),
    demos: &[Episode],
    optimizer: &mut Adam<F>,
    rng: &mut R,
    batch: &mut CloningBatch<F>,
) -> f64 {
    let (obs_dim, act_dim, batch_size) = sizes;
    let mut order: Vec<usize> = (0..demos.len()).collect();
    for i in (1..order.len()).rev() {
        let j = rand::RngExt::random_range(rng, 0..=i);
        order.swap(i, j);
    }
    let (mut total, mut batches) = (0.0, 0usize);
    for chunk in order.chunks(batch_size.max(1)) {
        let episodes: Vec<&Episode> = chunk.iter().map(|&i| &demos[i]).collect();
        let b = episodes.len();
        let rows = gather_padded(&episodes, (obs_dim, norm), act_dim, &mut batch.observations, &mut batch.taken);
        batch.steps.clear();
        batch.steps.extend(episodes.iter().map(|e| e.len()));
        let raw = policy.forward(&batch.observations, rows, b, &batch.steps);
        resize(&mut batch.mu, raw.len());
        mean_map.apply(raw, &mut batch.mu);
        let count: usize = batch.steps.iter().sum::<usize>() * act_dim;
        resize(&mut batch.d_mu, rows * b * act_dim);
        let mut loss = 0.0;
        for j in 0..b {
            for t in 0..batch.steps[j] {
                for i in 0..act_dim {
                    let at = (t * b + j) * act_dim + i;
                    let error = batch.mu[at].to_f64() - batch.taken[at].to_f64();
                    loss += error * error / count as f64;
                    batch.d_mu[at] = F::from_f64(2.0 * error / count as f64);
                }
            }
        }
        mean_map.backward(&batch.mu, &mut batch.d_mu);
        policy.params_mut().zero_grad();
        policy.backward(&batch.d_mu);
        optimizer.step(policy.params_mut());
        total += loss;
        batches += 1;
    }
    if batches == 0 { 0.0 } else { total / batches as f64 }
}
