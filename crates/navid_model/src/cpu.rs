//! Process-wide CPU settings for navid's small networks, applied once by [`tune_for_small_networks`].
//!
//! candle hands every matrix product to the gemm crate with rayon parallelism, and gemm splits a
//! product across threads once it exceeds 48·48·256 multiply-adds. The bundled policy's products
//! are just above that (a UNet convolution at batch 4 is about 3 M), where waking a second thread
//! costs more than it saves: on 2 cores `navid bench planner` spent a third of its time in
//! `sched_yield`. navid instead runs independent work side by side (the sample chunks of
//! [`crate::sampling`], the goal and observation encoders) and keeps each product on one thread
//! unless it is large enough for the split to pay.

use std::sync::Once;

/// Products below this many multiply-adds stay on one thread (about 1 ms of one core; gemm's
/// own default is 589,824).
pub const PRODUCT_THREADING_MIN_MACS: usize = 16 * 1024 * 1024;

static TUNE: Once = Once::new();

/// Raise gemm's threading threshold to [`PRODUCT_THREADING_MIN_MACS`] and flush denormals on
/// rayon's pool ([`crate::denormals`]). Idempotent; the thread that runs the network must still
/// call [`crate::denormals::flush_denormals_on_this_thread`] itself.
pub fn tune_for_small_networks() {
    TUNE.call_once(|| {
        gemm::set_threading_threshold(PRODUCT_THREADING_MIN_MACS);
        crate::denormals::flush_denormals();
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tuning_sets_the_threshold_once() {
        tune_for_small_networks();
        tune_for_small_networks();
        assert_eq!(gemm::get_threading_threshold(), PRODUCT_THREADING_MIN_MACS);
    }
}
