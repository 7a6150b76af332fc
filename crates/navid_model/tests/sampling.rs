//! The reverse loop is a pure function of the condition and the seed, runs every scheduler step
//! once, and lets a hook change the sample between steps.

mod common;

use candle_core::{DType, Device};
use candle_nn::VarBuilder;
use navid_core::ddpm::DdpmScheduler;
use navid_model::sampling::sample_actions;
use navid_model::Policy;
use rand::SeedableRng;

fn policy() -> Policy {
    let config = common::small_policy_config();
    let tensors = common::fixture("policy_golden.safetensors");
    Policy::new(config, VarBuilder::from_tensors(tensors, DType::F32, &Device::Cpu).pp("weights")).unwrap()
}

#[test]
fn same_seed_same_samples_and_the_hook_sees_every_step() {
    let policy = policy();
    let scheduler = DdpmScheduler::nomad();
    let tensors = common::fixture("policy_golden.safetensors");
    let condition = common::get(&tensors, "output.condition").narrow(0, 0, 1).unwrap();
    let run = |seed: u64, shift: f32| {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut steps = Vec::new();
        let out = sample_actions(&policy, &scheduler, &condition, 8, 8, &mut rng, |v| {
            steps.push(v.t);
            v.sample.iter_mut().for_each(|x| *x += shift);
        })
        .unwrap();
        (out, steps)
    };
    let (a, steps) = run(7, 0.0);
    assert_eq!(steps, (0..10).rev().collect::<Vec<_>>());
    assert_eq!(a.len(), 8 * 8 * 2);
    assert!(a.iter().all(|v| v.is_finite()));
    assert_eq!(run(7, 0.0).0, a, "a seed fixes the samples");
    assert_ne!(run(8, 0.0).0, a, "another seed gives other samples");
    let (shifted, _) = run(7, 0.05);
    assert_ne!(shifted, a, "the hook's change carries into the result");
    // Samples differ from each other (multimodal draws, not one copied 8 times).
    assert_ne!(a[..16], a[16..32]);
}

/// The batch runs through the network in chunks of `SAMPLES_PER_FORWARD` side by side; the
/// result must be that of one forward over the whole batch (7 samples: a full chunk and a short
/// one), with the noise drawn in the same order.
#[test]
fn chunked_sampling_equals_one_batch_forward() {
    use candle_core::Tensor;
    use rand_distr::{Distribution, StandardNormal};
    let policy = policy();
    let scheduler = DdpmScheduler::nomad();
    let tensors = common::fixture("policy_golden.safetensors");
    let condition = common::get(&tensors, "output.condition").narrow(0, 0, 1).unwrap();
    let (n, horizon) = (7, 8);
    assert!(n > navid_model::sampling::SAMPLES_PER_FORWARD);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let chunked = sample_actions(&policy, &scheduler, &condition, n, horizon, &mut rng, |_| {}).unwrap();

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let len = n * horizon * 2;
    let mut normal = || -> Vec<f32> { (0..len).map(|_| StandardNormal.sample(&mut rng)).collect() };
    let cond = condition.broadcast_as((n, condition.dim(1).unwrap())).unwrap().contiguous().unwrap();
    let mut sample = normal();
    for &t in scheduler.timesteps() {
        let x = Tensor::from_slice(&sample, (n, horizon, 2), &Device::Cpu).unwrap();
        let ts = Tensor::from_vec(vec![t as f32; n], n, &Device::Cpu).unwrap();
        let eps: Vec<f32> =
            policy.noise_pred_net.forward(&x, &ts, &cond).unwrap().flatten_all().unwrap().to_vec1().unwrap();
        sample = scheduler.step(&eps, t, &sample, &normal()).unwrap().prev_sample;
    }
    let worst = chunked.iter().zip(&sample).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
    assert!(worst < 1e-5, "chunked and whole-batch sampling differ by {worst}");
}

/// The twin must be exactly what a separate unguided run from the same seed gives, whether the
/// hook starts changing the sample late (guidance on the last steps), at once, or never; and
/// the guided result must be exactly what `sample_actions` with the same hook gives.
#[test]
fn the_unguided_twin_equals_a_separate_unguided_run_bit_for_bit() {
    use navid_model::sampling::sample_actions_with_unguided_twin;
    let policy = policy();
    let scheduler = DdpmScheduler::nomad();
    let tensors = common::fixture("policy_golden.safetensors");
    let condition = common::get(&tensors, "output.condition").narrow(0, 0, 1).unwrap();
    let (n, horizon, seed) = (8, 8, 5);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let rng = || rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let plain = sample_actions(&policy, &scheduler, &condition, n, horizon, &mut rng(), |_| {}).unwrap();
    for guided_from in [6usize, 9, 99] {
        let nudge = |t: usize, sample: &mut [f32]| {
            let on = t <= guided_from;
            if on {
                sample.iter_mut().for_each(|x| *x -= 0.03 * *x);
            }
            on
        };
        let (guided, twin) =
            sample_actions_with_unguided_twin(&policy, &scheduler, &condition, n, horizon, &mut rng(), |v| {
                nudge(v.t, v.sample)
            })
            .unwrap();
        let alone = sample_actions(&policy, &scheduler, &condition, n, horizon, &mut rng(), |v| {
            nudge(v.t, v.sample);
        })
        .unwrap();
        assert_eq!(bits(&twin), bits(&plain), "twin, guidance from t = {guided_from}");
        assert_eq!(bits(&guided), bits(&alone), "guided, guidance from t = {guided_from}");
        assert_ne!(bits(&guided), bits(&plain), "the nudge must change the guided chain");
    }
    // A hook that never changes anything: the twin is the guided chain itself.
    let (guided, twin) =
        sample_actions_with_unguided_twin(&policy, &scheduler, &condition, n, horizon, &mut rng(), |_| false).unwrap();
    assert_eq!(bits(&guided), bits(&plain));
    assert_eq!(bits(&twin), bits(&plain));
}

/// Classifier-free goal guidance: weight 1 is the goal's condition alone and weight 0 the masked
/// one, bit for bit; weight 2 follows ε(masked) + 2·(ε(goal) − ε(masked)) at every step (checked
/// against a reverse loop written out here), also with the unguided twin.
#[test]
fn goal_weighted_sampling_mixes_the_two_noise_predictions() {
    use candle_core::Tensor;
    use navid_model::sampling::{sample_actions_with_unguided_twin, Conditioning};
    use rand_distr::{Distribution, StandardNormal};
    let policy = policy();
    let scheduler = DdpmScheduler::nomad();
    let tensors = common::fixture("policy_golden.safetensors");
    let both = common::get(&tensors, "output.condition");
    let (goal, masked) = (both.narrow(0, 0, 1).unwrap(), both.narrow(0, 1, 1).unwrap());
    let (n, horizon, seed) = (6, 8, 3);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let rng = || rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let draw = |c: Conditioning<'_>| sample_actions(&policy, &scheduler, c, n, horizon, &mut rng(), |_| {}).unwrap();
    let goal_only = draw(Conditioning::from(&goal));
    let masked_only = draw(Conditioning::from(&masked));
    assert_ne!(bits(&goal_only), bits(&masked_only), "the two conditions must differ");
    assert_eq!(bits(&draw(Conditioning::classifier_free(&goal, &masked, 1.0))), bits(&goal_only));
    assert_eq!(bits(&draw(Conditioning::classifier_free(&goal, &masked, 0.0))), bits(&masked_only));

    let weighted = draw(Conditioning::classifier_free(&goal, &masked, 2.0));
    let mut rng = rng();
    let len = n * horizon * 2;
    let mut normal = || -> Vec<f32> { (0..len).map(|_| StandardNormal.sample(&mut rng)).collect() };
    let eps = |c: &Tensor, x: &[f32], t: usize| -> Vec<f32> {
        let c = c.broadcast_as((n, c.dim(1).unwrap())).unwrap().contiguous().unwrap();
        let x = Tensor::from_slice(x, (n, horizon, 2), &Device::Cpu).unwrap();
        let ts = Tensor::from_vec(vec![t as f32; n], n, &Device::Cpu).unwrap();
        policy.noise_pred_net.forward(&x, &ts, &c).unwrap().flatten_all().unwrap().to_vec1().unwrap()
    };
    let mut sample = normal();
    for &t in scheduler.timesteps() {
        let (g, m) = (eps(&goal, &sample, t), eps(&masked, &sample, t));
        let mixed: Vec<f32> = g.iter().zip(&m).map(|(g, m)| m + 2.0 * (g - m)).collect();
        sample = scheduler.step(&mixed, t, &sample, &normal()).unwrap().prev_sample;
    }
    let worst = weighted.iter().zip(&sample).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
    assert!(worst < 1e-5, "goal-weighted sampling differs from the written-out loop by {worst}");
    assert_ne!(bits(&weighted), bits(&goal_only));

    let (guided, twin) = sample_actions_with_unguided_twin(
        &policy,
        &scheduler,
        Conditioning::classifier_free(&goal, &masked, 2.0),
        n,
        horizon,
        &mut rng_for(seed),
        |v| {
            let on = v.t <= 4;
            if on {
                v.sample.iter_mut().for_each(|x| *x *= 0.97);
            }
            on
        },
    )
    .unwrap();
    assert_eq!(bits(&twin), bits(&weighted), "the twin is the weighted chain without the hook");
    assert_ne!(bits(&guided), bits(&weighted));
}

fn rng_for(seed: u64) -> rand_chacha::ChaCha8Rng {
    rand_chacha::ChaCha8Rng::seed_from_u64(seed)
}
