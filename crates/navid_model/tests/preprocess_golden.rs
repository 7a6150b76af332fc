//! navid's resize equals PIL's bilinear resize, which the training data went through
//! (fixture from `tests/fixtures/generate_resize_fixture.py`).

use navid_model::preprocess::resize_rgb;

#[test]
fn resize_matches_pil_bilinear() {
    let (w, h) = (160usize, 120usize);
    let mut rgb = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            rgb.push(((x * 3 + y * 5) % 256) as u8);
            rgb.push(((x * x + 7 * y) % 256) as u8);
            rgb.push((((x / 8 + y / 8) % 2) * 200 + x % 13) as u8);
        }
    }
    let ours = resize_rgb(&rgb, w, h, 96, 96).unwrap();
    let path = format!("{}/tests/fixtures/resize_golden.bin", env!("CARGO_MANIFEST_DIR"));
    let pil = std::fs::read(&path).unwrap();
    assert_eq!(ours.len(), pil.len());
    let diffs: Vec<i32> = ours.iter().zip(&pil).map(|(a, b)| (*a as i32 - *b as i32).abs()).collect();
    let max = diffs.iter().max().copied().unwrap_or(0);
    let off = diffs.iter().filter(|d| **d > 0).count();
    eprintln!("resize vs PIL: max {max}, {off} of {} values differ", diffs.len());
    assert_eq!(max, 0, "{off} values differ, by up to {max}");
}
