//! The board binaries' panic handlers. In release builds the handler calls a symbol that does
//! not exist, so a binary links only if the optimiser removed every panic path from the code it
//! calls: the proof that no firmware-core call on this board can panic. Debug builds exit QEMU
//! with a failure status instead.

#[cfg(not(debug_assertions))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    unsafe extern "Rust" {
        /// Deliberately undefined: referencing it makes any surviving panic path a link error.
        fn firmware_core_panic_path_remains_in_the_control_code() -> !;
    }
    // SAFETY: never runs; the link fails first if this handler is reachable.
    unsafe { firmware_core_panic_path_remains_in_the_control_code() }
}

#[cfg(debug_assertions)]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_FAILURE);
    #[allow(clippy::empty_loop)]
    loop {}
}
