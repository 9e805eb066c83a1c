//! ADC1 injected group, started by TIM1's TRGO2 at the top of each PWM period
//! ([`crate::bridge`]): armature currents of both axes and the bus voltage, 12 bits.
//!
//! | rank | channel | pin | signal |
//! |---|---|---|---|
//! | 1 | ADC1_IN1 | PA0 | axis 0 current, bidirectional shunt amplifier |
//! | 2 | ADC1_IN2 | PA1 | axis 1 current |
//! | 3 | ADC1_IN12 | PB1 | bus voltage through a divider |
//!
//! The scaling constants below are those of the reference driver (10 mΩ shunt, gain 8 around
//! mid-rail, 1:20 bus divider); set them for yours. The zero-current offsets are measured at
//! start with the bridges off.

use stm32g4::stm32g474::{ADC1, ADC12_COMMON};

/// ADC reference, V.
pub const VREF: f32 = 3.3;
/// Full scale, counts.
pub const FULL_SCALE: f32 = 4096.0;
/// Current per count: `VREF / 4096 / (R_shunt · gain)`, A.
pub const AMPS_PER_COUNT: f32 = VREF / FULL_SCALE / (0.010 * 8.0);
/// Bus voltage per count: `VREF / 4096 · divider`, V.
pub const VOLTS_PER_COUNT: f32 = VREF / FULL_SCALE * 20.0;

/// Power up, calibrate and enable ADC1, and arm its injected group on TIM1 TRGO2; `delay`
/// waits the given number of core cycles.
pub fn init(adc: &ADC1, common: &ADC12_COMMON, mut delay: impl FnMut(u32)) {
    // synchronous clock HCLK/4 = 42.5 MHz
    common
        .ccr()
        .modify(|_, w| w.ckmode().sync_div4().dual().independent());
    adc.cr().modify(|_, w| w.deeppwd().clear_bit());
    adc.cr().modify(|_, w| w.advregen().set_bit());
    // regulator start-up, 20 µs (t_ADCVREG_STUP)
    delay(170 * 20);
    adc.cr()
        .modify(|_, w| w.adcaldif().clear_bit().adcal().set_bit());
    while adc.cr().read().adcal().bit_is_set() {}
    delay(100);
    adc.isr().write(|w| w.adrdy().clear_bit_by_one());
    adc.cr().modify(|_, w| w.aden().set_bit());
    while adc.isr().read().adrdy().bit_is_clear() {}
    // 24.5-cycle sampling (0.58 µs) on the three channels
    adc.smpr1()
        .modify(|_, w| w.smp1().cycles24_5().smp2().cycles24_5());
    adc.smpr2().modify(|_, w| w.smp12().cycles24_5());
    adc.jsqr().write(|w| {
        // SAFETY: channel numbers 1, 2 and 12 exist on ADC1 (5-bit fields).
        unsafe { w.jl().set(2).jsq1().bits(1).jsq2().bits(2).jsq3().bits(12) }
            .jextsel()
            .tim1_trgo2()
            .jexten()
            .rising_edge()
    });
    adc.cr().modify(|_, w| w.jadstart().set_bit());
}

/// One injected sequence's raw counts, if it has completed (clears the flag).
#[inline]
pub fn take(adc: &ADC1) -> Option<[u16; 3]> {
    if adc.isr().read().jeos().bit_is_clear() {
        return None;
    }
    adc.isr().write(|w| w.jeos().clear_bit_by_one());
    Some([0, 1, 2].map(|k| adc.jdr(k).read().jdata().bits()))
}

/// Interrupt at the end of each injected sequence.
pub fn listen(adc: &ADC1) {
    adc.ier().modify(|_, w| w.jeosie().set_bit());
}
