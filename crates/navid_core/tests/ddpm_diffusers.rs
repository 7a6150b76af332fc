//! navid_core's DDPM scheduler against diffusers' DDPMScheduler configured as NoMaD's
//! (fixture from `tests/fixtures/generate_ddpm_fixture.py`).

use navid_core::DdpmScheduler;
use serde_json::Value;

fn floats(v: &Value) -> Vec<f32> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect()
}

#[test]
fn ddpm_matches_diffusers() {
    let text = include_str!("fixtures/ddpm_nomad.json");
    let fixture: Value = serde_json::from_str(text).unwrap();
    let s = DdpmScheduler::nomad();
    // diffusers works in float32; navid in float64.
    for (ours, theirs) in s.betas().iter().zip(floats(&fixture["betas"])) {
        assert!((ours - theirs as f64).abs() < 1e-6, "beta {ours} vs {theirs}");
    }
    for (ours, theirs) in s.alphas_cumprod().iter().zip(floats(&fixture["alphas_cumprod"])) {
        assert!((ours - theirs as f64).abs() < 1e-6, "alpha_cumprod {ours} vs {theirs}");
    }
    let timesteps: Vec<usize> =
        fixture["timesteps"].as_array().unwrap().iter().map(|t| t.as_u64().unwrap() as usize).collect();
    assert_eq!(s.timesteps(), timesteps.as_slice());
    let steps = fixture["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 10);
    for step in steps {
        let t = step["t"].as_u64().unwrap() as usize;
        let out = s.step(&floats(&step["epsilon"]), t, &floats(&step["sample"]), &floats(&step["noise"])).unwrap();
        for (name, ours) in [("prev_sample", &out.prev_sample), ("pred_original_sample", &out.pred_original_sample)] {
            for (a, b) in ours.iter().zip(floats(&step[name])) {
                assert!((a - b).abs() < 1e-4, "t={t} {name}: {a} vs {b}");
            }
        }
    }
}
