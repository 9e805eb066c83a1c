//! Quadrature encoders on TIM3 (axis 0) and TIM4 (axis 1): encoder mode 3 (both edges of both
//! channels, 4 counts per line), input filter 8 samples, free-running 16-bit counter that the
//! firmware's wrap-safe decoder ([`firmware_core::estimate::Encoder`]) reads every tick.

use stm32g4::stm32g474::tim3::RegisterBlock;

/// Configure and start `tim` as a quadrature counter.
pub fn init(tim: &RegisterBlock) {
    tim.ccmr1_input().write(|w| {
        w.cc1s()
            .ti1()
            .ic1f()
            .fck_int_n8()
            .cc2s()
            .ti2()
            .ic2f()
            .fck_int_n8()
    });
    tim.arr().write(|w| w.arr().set(0xffff));
    // SAFETY: SMS = 0b011 is encoder mode 3 (RM0440 §29.4.3).
    tim.smcr().write(|w| unsafe { w.sms().bits(0b011) });
    tim.cr1().write(|w| w.cen().enabled());
}

/// The counter register.
#[inline]
pub fn read(tim: &RegisterBlock) -> u32 {
    tim.cnt().read().bits() & 0xffff
}
