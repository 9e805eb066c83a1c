//! The bare-metal panic handlers. In release builds the handler calls a symbol that does not
//! exist, so C firmware linking the staticlib links only if the optimiser removed every panic
//! path from the API (link without `--gc-sections` and that covers every exported function,
//! not only the ones a firmware calls). Debug builds loop, which a debugger shows.

#[cfg(all(target_os = "none", not(debug_assertions)))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    #[allow(unsafe_code)]
    unsafe extern "Rust" {
        /// Deliberately undefined: referencing it makes any surviving panic path a link error.
        fn servo_capi_panic_path_remains_in_the_c_api() -> !;
    }
    // SAFETY: never runs; the link fails first if this handler is reachable.
    #[allow(unsafe_code)]
    unsafe {
        servo_capi_panic_path_remains_in_the_c_api()
    }
}

#[cfg(all(target_os = "none", debug_assertions))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    #[allow(clippy::empty_loop)]
    loop {}
}
