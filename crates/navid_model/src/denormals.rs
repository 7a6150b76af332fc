//! Flush-to-zero for inference. Diffusion networks produce many tiny values, and x86 CPUs slow
//! down by large factors on denormal floats; candle has no switch for this, so navid sets the
//! MXCSR flush-to-zero (0x8000) and denormals-are-zero (0x0040) bits itself, on the calling
//! thread and on every thread of rayon's global pool (where candle's matrix products run).

/// Set FTZ/DAZ on this thread. Returns whether the CPU has the bits (x86-64 only).
pub fn flush_denormals_on_this_thread() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        let mut csr: u32 = 0;
        // SAFETY: stmxcsr/ldmxcsr read and write this thread's SSE control register; setting
        // FTZ and DAZ changes only how denormal floats are rounded.
        unsafe {
            std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack));
            csr |= 0x8040;
            std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack));
        }
        true
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Set FTZ/DAZ on this thread and on all of rayon's global pool.
pub fn flush_denormals() -> bool {
    rayon::broadcast(|_| flush_denormals_on_this_thread());
    flush_denormals_on_this_thread()
}

/// This thread's MXCSR flush bits (0x8040 when set), for tests and diagnostics.
pub fn flush_bits() -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        let mut csr: u32 = 0;
        // SAFETY: reads this thread's SSE control register.
        unsafe { std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack)) };
        csr & 0x8040
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn denormals_become_zero_once_flushed() {
        let h = std::thread::spawn(|| {
            let tiny = std::hint::black_box(1e-39f32); // denormal
            let before = std::hint::black_box(tiny) * std::hint::black_box(0.5f32);
            assert!(before > 0.0);
            assert!(flush_denormals());
            assert_eq!(flush_bits(), 0x8040);
            let after = std::hint::black_box(tiny) * std::hint::black_box(0.5f32);
            assert_eq!(after, 0.0);
            let pool: Vec<u32> = rayon::broadcast(|_| flush_bits());
            assert!(pool.iter().all(|b| *b == 0x8040), "{pool:?}");
        });
        h.join().unwrap();
    }
}
